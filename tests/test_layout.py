"""The tests mirror the code: every folder under tests/ names a folder of the project at the same
place (tests/fastposecnn/model/ tests fastposecnn/model/), so a test's home says what it tests."""

import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def unmirrored(root):
    """Folders under root/tests/ (relative to it, sorted, the topmost of each stray branch) with
    no folder at root/<same path>; caches (__pycache__) and hidden folders are not test folders."""
    tests = os.path.join(root, "tests")
    stray = []
    for folder, subfolders, _ in os.walk(tests):
        mirrored = []
        for name in sorted(d for d in subfolders if not d.startswith(("__", "."))):
            rel = os.path.relpath(os.path.join(folder, name), tests)
            if os.path.isdir(os.path.join(root, rel)):
                mirrored.append(name)
            else:
                stray.append(rel)
        subfolders[:] = mirrored
    return stray


def test_every_test_folder_names_a_folder_of_the_project():
    assert os.path.isdir(os.path.join(ROOT, "tests", "fastposecnn", "model"))
    assert unmirrored(ROOT) == []


def test_a_test_folder_for_a_missing_sub_package_is_named(tmp_path):
    for rel in ("fastposecnn/model", "tests/fastposecnn/model", "tests/fastposecnn/foo/bar",
                "tests/fastposecnn/model/__pycache__"):
        (tmp_path / rel).mkdir(parents=True)
    assert unmirrored(str(tmp_path)) == [os.path.join("fastposecnn", "foo")]
