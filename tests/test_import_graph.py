"""The house's one-way data flow: nocs is the ground floor, datagen and metrics stand on it alone,
fastposecnn on nocs (and on metrics only to validate in-process), and no module imports another
that imports it back (no cycles, lazy imports included). Inside datagen, each room stands on the
rooms below it only (the command line, a run and its worker on top), and test fixtures are for
tests alone."""

import ast
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("nocs", "datagen", "fastposecnn", "metrics")
ALLOWED = {"nocs": set(), "datagen": {"nocs"}, "metrics": {"nocs"}, "fastposecnn": {"nocs", "metrics"}}
# datagen's rooms -> the rooms each may import besides itself, limits and interrupts (and of
# config only its constants, the choices of keys: never the resolution of a config); the top
# modules (cli, run, worker, config) may import every room but testing
DATAGEN_ROOMS = {
    "meshes": {"config"},
    "scene": {"config", "meshes"},
    "render": {"meshes", "scene"},
    "rgbd": {"scene"},
    "output": {"meshes"},
    "tools": {"output"},
    "testing": {"scene", "render"},
    "release": {"config"},
}
DATAGEN_FLOOR = {"limits", "interrupts", "shards"}   # import no other datagen module but each other


def modules():
    """{dotted module name: [dotted names it imports from the project]}."""
    graph = {}
    for pkg in PACKAGES:
        for folder, _, files in os.walk(os.path.join(ROOT, pkg)):
            for name in files:
                if not name.endswith(".py"):
                    continue
                path = os.path.join(folder, name)
                mod = os.path.relpath(path, ROOT)[:-3].replace(os.sep, ".").removesuffix(".__init__")
                tree = ast.parse(open(path).read())
                deps = []
                for node in ast.walk(tree):
                    if isinstance(node, ast.Import):
                        deps += [a.name for a in node.names]
                    elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                        deps.append(node.module)
                        deps += [f"{node.module}.{a.name}" for a in node.names]
                graph[mod] = [d for d in deps if d.split(".")[0] in PACKAGES]
    return graph


def test_packages_import_only_downwards():
    for mod, deps in modules().items():
        pkg = mod.split(".")[0]
        for d in deps:
            other = d.split(".")[0]
            assert other == pkg or other in ALLOWED[pkg], f"{mod} imports {d}"
    uses = [m for m, deps in modules().items() if any(d.startswith("metrics") for d in deps)
            and m.startswith("fastposecnn")]
    assert uses == ["fastposecnn.training.validate"]


def test_datagen_rooms_import_only_downwards():
    graph = modules()
    assert set(DATAGEN_ROOMS) <= {m.split(".")[1] for m in graph if m.count(".") >= 2}
    for mod, deps in graph.items():
        parts = mod.split(".")
        if parts[0] != "datagen" or len(parts) == 1:
            continue
        for d in (d for d in deps if d.startswith("datagen.")):
            other = d.split(".")
            if parts[1] in DATAGEN_FLOOR:
                assert other[1] in DATAGEN_FLOOR, f"{mod} imports {d}"
            elif parts[1] not in DATAGEN_ROOMS:                # the top: cli, run, worker, config
                assert other[1] != "testing", f"{mod} imports the test fixture {d}"
            elif other[1] == "config":
                assert len(other) == 2 or other[2].isupper(), f"{mod} imports {d} (a room reads constants only)"
                assert "config" in DATAGEN_ROOMS[parts[1]], f"{mod} imports {d}"
            else:
                assert other[1] in DATAGEN_ROOMS[parts[1]] | DATAGEN_FLOOR | {parts[1]}, f"{mod} imports {d}"


def test_no_import_cycles():
    graph = modules()
    edges = {m: {d for d in deps if d in graph and d != m} for m, deps in graph.items()}
    state = {}

    def visit(m, path):
        state[m] = "open"
        for d in sorted(edges[m]):
            if state.get(d) == "open" and not m.startswith(d + ".") and not d.startswith(m + "."):
                raise AssertionError("import cycle: " + " -> ".join(path + [d]))
            if d not in state:
                visit(d, path + [d])
        state[m] = "done"

    for m in sorted(edges):
        if m not in state:
            visit(m, [m])


def test_metrics_rooms_stand_on_the_scoring_core():
    """metrics' scoring core (ap, iou3d, matching, pose_errors, evaluate) imports neither room;
    report/ does not import compare/ (compare renders with report's blocks); cli sits on top."""
    graph = modules()
    rooms = ("metrics.report", "metrics.compare")
    core = [m for m in graph if m.startswith("metrics.") and not m.startswith(rooms + ("metrics.cli",
                                                                                      "metrics.testing"))]
    assert {"metrics.ap", "metrics.iou3d", "metrics.matching", "metrics.pose_errors",
            "metrics.evaluate"} <= set(core)
    for mod in core:
        assert not [d for d in graph[mod] if d.startswith(rooms)], mod
    for mod in [m for m in graph if m.startswith("metrics.report")]:
        assert not [d for d in graph[mod] if d.startswith("metrics.compare")], mod
