# The installed tree: cmake --install puts the CLI, headers, libraries, CMake package, gonio.pc,
# udev rules and the Python package under a prefix; a separate CMake project finds the package
# and links it; the Python package imports from the prefix with a clean environment; cpack -G DEB
# makes a package of the same with its Debian dependencies.
import json
import os
import pathlib
import subprocess

import pytest

from conftest import BUILD_DIR, DATA, PYTHON, SOURCE_DIR, run_cli

CONSUMER_CMAKE = """\
cmake_minimum_required(VERSION 3.25)
project(gonio_consumer CXX)
find_package(gonio 0.1 CONFIG REQUIRED)
foreach(t gonio core drivers sim store fit acquisition output)
  if(NOT TARGET gonio::${t})
    message(FATAL_ERROR "gonio::${t} missing")
  endif()
endforeach()
add_executable(consumer main.cpp)
target_link_libraries(consumer PRIVATE gonio::gonio)
add_executable(store_only store_only.cpp)
target_link_libraries(store_only PRIVATE gonio::store)
"""

CONSUMER_MAIN = """\
// Fits a sample file through the installed libraries and prints the cost as gonio fit does.
#include <cstdio>
#include "gonio/core/material.hpp"
#include "gonio/fit/fit.hpp"
#include "gonio/store/io.hpp"
int main(int argc, char** argv) {
  if (argc < 2) return 2;
  const gonio::SampleSet data = gonio::read_samples(argv[1]);
  gonio::FitOptions opts;
  opts.print_warnings = false;
  const gonio::FitResult r = gonio::fit_phong(data, opts);
  std::printf("%zu %.17g\\n", data.size(), r.info.cost);
  return 0;
}
"""

STORE_ONLY = """\
// Only the store layer (and core below it).
#include <cstdio>
#include "gonio/store/io.hpp"
int main(int argc, char** argv) {
  std::printf("%zu\\n", argc > 1 ? gonio::read_samples(argv[1]).size() : 0);
  return 0;
}
"""


@pytest.fixture(scope="module")
def prefix(tmp_path_factory):
    root = tmp_path_factory.mktemp("prefix")
    subprocess.run(["cmake", "--install", str(BUILD_DIR), "--prefix", str(root)], check=True,
                   capture_output=True)
    return root


def test_the_install_holds_everything(prefix):
    assert os.access(prefix / "bin" / "gonio", os.X_OK)
    libs = list(prefix.glob("lib*/**/libgonio_*.a"))
    assert {p.name for p in libs} == {f"libgonio_{l}.a" for l in
                                      ["core", "drivers", "sim", "store", "fit", "acquisition", "output"]}
    cmake_dir = next(prefix.glob("lib*/**/cmake/gonio"))
    assert (cmake_dir / "gonioConfig.cmake").exists() and (cmake_dir / "gonioConfigVersion.cmake").exists()
    assert "find_dependency(Ceres)" in (cmake_dir / "gonioConfig.cmake").read_text()
    assert (prefix / "lib" / "udev" / "rules.d" / "70-gonio.rules").exists()
    package = prefix / "lib" / "python3" / "dist-packages" / "gonio"
    for f in ["__init__.py", "__init__.pyi", "_gonio.pyi", "py.typed"]:
        assert (package / f).exists(), f
    assert list(package.glob("_gonio*.so"))


def test_only_the_public_headers_are_installed(prefix):
    installed = {p.relative_to(prefix / "include").as_posix() for p in (prefix / "include").rglob("*.hpp")}
    public = {p.relative_to(SOURCE_DIR / "include").as_posix()
              for p in (SOURCE_DIR / "include").rglob("*.hpp")}
    assert installed == public
    assert not any("/src/" in p or p.startswith("src") for p in installed)


def test_the_installed_cli_runs(prefix):
    out = subprocess.run([str(prefix / "bin" / "gonio"), "--version"], capture_output=True, text=True)
    assert out.stdout.startswith("gonio ")


def test_a_separate_cmake_project_builds_against_the_package(prefix, tmp_path):
    (tmp_path / "CMakeLists.txt").write_text(CONSUMER_CMAKE)
    (tmp_path / "main.cpp").write_text(CONSUMER_MAIN)
    (tmp_path / "store_only.cpp").write_text(STORE_ONLY)
    build = tmp_path / "build"
    subprocess.run(["cmake", "-S", str(tmp_path), "-B", str(build), "-G", "Ninja",
                    "-DCMAKE_BUILD_TYPE=Release", f"-DCMAKE_PREFIX_PATH={prefix}"],
                   check=True, capture_output=True)
    built = subprocess.run(["cmake", "--build", str(build), "-j2"], capture_output=True, text=True)
    assert built.returncode == 0, built.stdout + built.stderr
    out = subprocess.run([str(build / "consumer"), str(DATA / "plastic.csv")], capture_output=True,
                         text=True, check=True).stdout.split()
    cli = json.loads(run_cli("fit", DATA / "plastic.csv").stdout)
    assert int(out[0]) == 1200 and float(out[1]) == cli["fit"]["cost"]
    n = subprocess.run([str(build / "store_only"), str(DATA / "plastic.csv")], capture_output=True,
                       text=True, check=True).stdout.strip()
    assert n == "1200"


def test_pkg_config_finds_the_libraries(prefix):
    pc_dir = next(prefix.glob("lib*/**/pkgconfig"))
    env = {"PKG_CONFIG_PATH": str(pc_dir), "PATH": os.environ["PATH"]}
    out = subprocess.run(["pkg-config", "--cflags", "--libs", "gonio"], capture_output=True,
                         text=True, env=env, check=True).stdout
    assert "-lgonio_core" in out and '-DGONIO_VERSION=\\"' in out
    include = next(a[2:] for a in out.split() if a.startswith("-I") and "include" in a and str(pc_dir) in a)
    assert (pathlib.Path(include) / "gonio" / "core" / "samples.hpp").exists()


def test_the_installed_module_imports_with_a_clean_environment(prefix, tmp_path):
    site = prefix / "lib" / "python3" / "dist-packages"
    code = ("import gonio, numpy; s = gonio.read(%r); r = gonio.fit(s); "
            "print(gonio.__file__); print(len(s), repr(r.cost))") % str(DATA / "plastic.csv")
    out = subprocess.run(["/usr/bin/python3", "-c", code], capture_output=True, text=True,
                         cwd=tmp_path, env={"PYTHONPATH": str(site), "PATH": "/usr/bin:/bin"})
    assert out.returncode == 0, out.stderr
    where, facts = out.stdout.splitlines()
    assert where.startswith(str(site))
    cli = json.loads(run_cli("fit", DATA / "plastic.csv").stdout)
    assert facts == f"1200 {cli['fit']['cost']!r}"


def test_cpack_makes_a_debian_package(tmp_path):
    made = subprocess.run(["cpack", "-G", "DEB", "--config", str(BUILD_DIR / "CPackConfig.cmake"),
                           "-B", str(tmp_path)], capture_output=True, text=True, cwd=tmp_path)
    assert made.returncode == 0, made.stdout + made.stderr
    deb = next(tmp_path.glob("gonio_*.deb"))
    fields = subprocess.run(["dpkg-deb", "-f", str(deb), "Package", "Depends"], capture_output=True,
                            text=True, check=True).stdout
    assert "Package: gonio" in fields
    for dependency in ["python3 (>= 3.", "python3-numpy", "libusb-1.0-0", "libopenexr", "libstdc++6"]:
        assert dependency in fields, dependency
    files = subprocess.run(["dpkg-deb", "-c", str(deb)], capture_output=True, text=True, check=True).stdout
    for path in ["./usr/bin/gonio", "./usr/lib/udev/rules.d/70-gonio.rules",
                 "./usr/lib/python3/dist-packages/gonio/__init__.py", "gonioConfig.cmake",
                 "./usr/include/gonio/core/samples.hpp", "gonio.pc"]:
        assert path in files, path
