"""The guard of numba's kernel cache (mpsflow.perf.kernel_cache)."""

from mpsflow.perf import kernel_cache


def test_cached_kernels_go_when_any_source_changes(tmp_path, monkeypatch):
    """A package folder with cached kernels in two subfolders: the first check stamps
    it (and clears what it cannot vouch for), an unchanged tree keeps its cache, and an
    edit of one source, in a module other than the cached kernels', clears them all."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    pkg = tmp_path / "pkg"
    (pkg / "kernels" / "__pycache__").mkdir(parents=True)
    (pkg / "__pycache__").mkdir()
    (pkg / "kernels" / "operators.py").write_text("def distance_sq(): return 1\n")
    (pkg / "assembly.py").write_text("def count(): return 2\n")

    def cache():
        for path in (pkg / "kernels" / "__pycache__" / "operators.f-1.py311.nbi",
                     pkg / "__pycache__" / "assembly.count-1.py311.1.nbc"):
            path.write_text("compiled")

    cache()
    assert kernel_cache.check(pkg)  # no stamp yet: cleared and stamped
    assert not list(pkg.rglob("*.nb?"))
    cache()
    assert not kernel_cache.check(pkg)  # unchanged sources: the cache stays
    assert len(list(pkg.rglob("*.nb?"))) == 2
    (pkg / "kernels" / "operators.py").write_text("def distance_sq(): return 3\n")
    assert kernel_cache.check(pkg)
    assert not list(pkg.rglob("*.nb?"))
    stamp = (pkg / "__pycache__" / kernel_cache.STAMP).read_text()
    assert stamp == kernel_cache.source_hash(pkg)


def test_only_numba_cache_files_in_pycache_folders_go(tmp_path, monkeypatch):
    """A stale cache loses its ``*.nbi``/``*.nbc`` files in ``__pycache__`` folders;
    files of those names elsewhere in the package, and other cache files, stay."""
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    pkg = tmp_path / "pkg"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "data").mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    cached = pkg / "__pycache__" / "a.f-1.py311.nbi"
    kept = [pkg / "data" / "table.nbc", pkg / "notes.nbi",
            pkg / "__pycache__" / "a.cpython-311.pyc"]
    for path in (cached, *kept):
        path.write_text("x")
    assert kernel_cache.check(pkg)
    assert not cached.exists() and all(path.exists() for path in kept)


def test_ensure_checks_once_per_process(tmp_path, monkeypatch):
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    monkeypatch.setattr(kernel_cache, "_checked", set())
    (tmp_path / "__pycache__").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    assert kernel_cache.ensure(tmp_path)  # no stamp yet
    (tmp_path / "a.py").write_text("x = 2\n")
    (tmp_path / "__pycache__" / "a.f-1.py311.nbi").write_text("compiled")
    assert not kernel_cache.ensure(tmp_path)  # checked already: left alone
    assert (tmp_path / "__pycache__" / "a.f-1.py311.nbi").exists()
    assert kernel_cache.check(tmp_path)  # the explicit check still sees the change


def test_importing_mpsflow_neither_hashes_nor_deletes():
    """Importing the package (and building a case) walks no source tree; building a
    Simulation checks the cache, once per process."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    import mpsflow

    code = ("import pathlib\n"
            "walks = []\n"
            "rglob = pathlib.Path.rglob\n"
            "def spy(self, pattern, *a, **k):\n"
            "    walks.append(pattern)\n"
            "    return rglob(self, pattern, *a, **k)\n"
            "pathlib.Path.rglob = spy\n"
            "import mpsflow\n"
            "from mpsflow.cases import get_case\n"
            "case = get_case('hydrostatic')\n"
            "p = case.parameters(particle_distance=0.05)\n"
            "setup = case.build(p)\n"
            "print(len(walks))\n"
            "mpsflow.Simulation(p, setup)\n"
            "n = len(walks)\n"
            "mpsflow.Simulation(p, case.build(p))\n"
            "print(int(n > 0), len(walks) - n)\n")
    src = str(Path(mpsflow.__file__).resolve().parents[1])
    env = {**os.environ, "PYTHONPATH": src + os.pathsep + os.environ.get("PYTHONPATH", "")}
    env.pop("NUMBA_CACHE_DIR", None)
    out = subprocess.run([sys.executable, "-c", code], env=env, check=True,
                         capture_output=True, text=True).stdout.split()
    assert out == ["0", "1", "0"]


def test_a_cache_elsewhere_is_left_alone(tmp_path, monkeypatch):
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "elsewhere"))
    (tmp_path / "__pycache__").mkdir()
    (tmp_path / "a.py").write_text("x = 1\n")
    (tmp_path / "__pycache__" / "a.f-1.py311.nbi").write_text("compiled")
    assert not kernel_cache.check(tmp_path)
    assert (tmp_path / "__pycache__" / "a.f-1.py311.nbi").exists()


def test_every_cached_kernel_has_a_cache_entry_of_its_own():
    """numba files a cached kernel under its function's module, name and line, and finds
    it again by signature and code, not by flags (such as ``parallel``): two compiled
    twins of one Python function would share the entry and load each other's code.
    Every cached kernel of the package must therefore have an index file of its own."""
    import importlib
    import pkgutil

    from numba.core.registry import CPUDispatcher

    import mpsflow

    seen = {}
    for info in pkgutil.walk_packages(mpsflow.__path__, "mpsflow."):
        if info.name.endswith(".__main__"):
            continue  # runs the command line
        module = importlib.import_module(info.name)
        for name, obj in vars(module).items():
            if not isinstance(obj, CPUDispatcher) or obj._cache is None:
                continue
            if getattr(obj, "__module__", module.__name__) != module.__name__:
                continue  # imported from another module: counted there
            cache = obj._cache
            if not getattr(cache, "_enabled", True):
                continue
            index = (cache._cache_path, cache._cache_file._index_name)
            assert index not in seen, f"{info.name}.{name} shares {index[1]} with {seen[index]}"
            seen[index] = f"{info.name}.{name}"
    assert any("row_marks_serial" in i[1] for i in seen)  # the twins were found
