"""nocs.entry.import_command: the command module is imported with the cyclic collector paused,
and what the import made is frozen out of later collections (a faster start and exit)."""

import gc
import subprocess
import sys

import pytest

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
"""


def test_import_command_pauses_the_collector_and_freezes_what_it_imported():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr


def test_import_command_of_a_missing_name_raises_and_leaves_the_collector_on():
    from nocs.entry import import_command
    with pytest.raises(AttributeError):
        import_command("json", "no_such_function")
    assert gc.isenabled()
