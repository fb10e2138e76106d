"""The layers' imports: cmctd never imports Ray, and what a tree actor runs never imports torch."""


def test_layers_cmctd_never_imports_ray_and_trees_never_import_torch():
    import subprocess
    import sys

    code = ("import sys, cmctd.planning.registry, cmctd.search.connectivity, cmctd.search.graph_file, cmctd.search.waypoints; "
            "assert 'ray' not in sys.modules, 'cmctd imported ray'; "
            "import cmctd.runtime.tree_worker, cmctd.runtime.graph_search, cmctd.runtime.preplan; "
            "assert 'ray' not in sys.modules, 'runtime logic imported ray'")
    assert subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).returncode == 0
    tree_only = ("import sys, cmctd.runtime.tree_worker, cmctd.runtime.trees, cmctd.runtime.backend, "
                 "cmctd.runtime.batching, cmctd.cube.knowledge; assert 'torch' not in sys.modules and 'ray' not in sys.modules; "
                 # a tree actor imports the model-server actor's module too (to use its handle): a torch
                 # import there cost 1-2 s in each of 71 tree processes (start-up 124 s instead of 31 s)
                 "import cmctd.actors.tree_actor, cmctd.actors.model_server; assert 'torch' not in sys.modules")
    out = subprocess.run([sys.executable, "-c", tree_only], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr


def _imports():
    """Every module of the four layers and the cmctd modules it imports: (at the top of the module,
    anywhere in it), read from the source."""
    import ast
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    folders = {"cmctd": "cmctd", "runtime": "cmctd.runtime", "actors": "cmctd.actors", "cluster": "cmctd.cluster"}
    modules = {}
    for folder, package in folders.items():
        for path in (root / folder).rglob("*.py"):
            parts = path.relative_to(root / folder).with_suffix("").parts
            name = ".".join((package, *parts)).removesuffix(".__init__")
            modules[name] = path
    found = {}
    for name, path in modules.items():
        tree = ast.parse(path.read_text())
        top, anywhere = set(), set()
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                targets = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            elif isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            else:
                continue
            targets = {t for t in targets if t in modules}
            anywhere |= targets
            if node in tree.body:
                top |= targets
        found[name] = (top, anywhere)
    return found


def test_no_import_circle_and_no_import_up_the_layers():
    """No circle among the modules' top-level imports (none is dodged by an import inside a function
    either: the lazy imports left load Ray, torch or plotting only where needed); cmctd <- runtime <-
    actors <- cluster; the shared sub-packages never import a world family's."""
    import networkx as nx

    found = _imports()
    graph = nx.DiGraph([(a, b) for a, (top, _) in found.items() for b in top if b != a])
    cycles = list(nx.simple_cycles(graph))
    assert not cycles, f"import circles: {cycles[:3]}"
    full = nx.DiGraph([(a, b) for a, (_, anywhere) in found.items() for b in anywhere if b != a])
    assert not list(nx.simple_cycles(full)), "an import inside a function closes a circle"
    layer = {"cmctd.runtime": 1, "cmctd.actors": 2, "cmctd.cluster": 3}

    def rank(m: str) -> int:
        return next((r for p, r in layer.items() if m == p or m.startswith(p + ".")), 0)

    shared = ("cmctd.diffusion", "cmctd.search", "cmctd.planning")
    families = ("cmctd.pointmaze", "cmctd.cube", "cmctd.visual")
    for a, (_, anywhere) in found.items():
        for b in anywhere:
            assert rank(b) <= rank(a), f"{a} imports {b}, a layer above it"
            if a.startswith(shared):
                assert not b.startswith(families), f"shared {a} imports the family module {b}"
