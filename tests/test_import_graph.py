"""The house's one-way data flow: nocs is the ground floor, datagen and metrics stand on it alone,
fastposecnn on nocs (and on metrics only to validate in-process), and no module imports another
that imports it back (no cycles, lazy imports included)."""

import ast
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("nocs", "datagen", "fastposecnn", "metrics")
ALLOWED = {"nocs": set(), "datagen": {"nocs"}, "metrics": {"nocs"}, "fastposecnn": {"nocs", "metrics"}}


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
