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
