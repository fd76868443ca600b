"""nocs.entry.import_command: the command module is imported with the cyclic collector paused,
and what the import made is frozen out of later collections (a faster start and exit). Probed in
a subprocess: a freeze in the test process would keep its objects from the collector."""

import subprocess
import sys

PROBE = """
import gc, sys
from nocs.entry import import_command
before = gc.get_freeze_count()
dumps = import_command("json", "dumps")
assert dumps('x') == '"x"' and gc.isenabled(), "returns the name, collector back on"
assert gc.get_freeze_count() > before, "the import's objects are frozen"
try:
    import_command("no_such_module_here", "main")
except ModuleNotFoundError:
    assert gc.isenabled(), "a failed import turns the collector back on too"
else:
    sys.exit("the missing module imported")
try:
    import_command("json", "no_such_function")
except AttributeError:
    assert gc.isenabled(), "a missing name leaves the collector on"
else:
    sys.exit("the missing name was found")
"""


def test_import_command_pauses_the_collector_and_freezes_what_it_imported():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
