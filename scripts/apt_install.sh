#!/usr/bin/env bash
# apt_install.sh WHAT PACKAGE...: install the Debian packages among PACKAGE... that are not yet
# installed, quietly (apt-get, as root or through sudo); WHAT says why, in one line.
set -euo pipefail
what=$1; shift
missing=()
for pkg in "$@"; do
  dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed' || missing+=("$pkg")
done
[ ${#missing[@]} -eq 0 ] && exit 0
if ! command -v apt-get >/dev/null; then
  echo "setup: no apt-get here: install ${missing[*]} ($what) yourself, then run the set-up again" >&2
  exit 1
fi
echo "setup: installing ${missing[*]} ($what)"
SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
$SUDO apt-get update -qq
DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
