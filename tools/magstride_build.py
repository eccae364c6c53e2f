"""The build trees the tools run from: configured from CMakePresets.json when
missing, then the targets a tool needs built. A machine that cannot build yet
(no cmake, no compiler, a library missing) gets one message that says what to
run, and exit status 2, instead of a traceback.

As a module:  ensure_built("accuracy", ["magstride-sim", "magstride-eval"])
From a shell: python3 tools/magstride_build.py --tool tools/bench --preset release TARGET...
"""
import argparse
import os
import shutil
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LOCK = "/tmp/magstride-build.lock"
INSTALL_HINT = "on a fresh machine run scripts/install-deps first (cmake, ninja, the compilers, the libraries)"
# What each preset's configure step needs on PATH before it can start.
PRESET_PROGRAMS = {"release": ["cmake", "ninja", "c++"], "debug-asan": ["cmake", "ninja", "c++"],
                   "cortex-m7": ["cmake", "ninja", "arm-none-eabi-g++"]}
TAIL_LINES = 40  # of a failed step's output: the error, not the whole log


def fail(tool, why, hint=INSTALL_HINT):
    """The tool's one-line reason and what to run; exit status 2."""
    print(f"{tool}: {why}", file=sys.stderr)
    if hint:
        print(f"{tool}: {hint}", file=sys.stderr)
    sys.exit(2)


def tree_of(preset):
    return os.path.join(ROOT, "build", preset)


def require_programs(tool, programs):
    """Exit 2 naming the first of `programs` that is not on PATH."""
    for prog in programs:
        if shutil.which(prog) is None:
            fail(tool, f"'{prog}' is not installed (not on PATH)")


def require_files(tool, paths, hint="build them first (run the tool without --no-build)"):
    """Exit 2 naming the first of `paths` that does not exist."""
    for p in paths:
        if not os.path.exists(p):
            fail(tool, f"{os.path.relpath(p, ROOT)} is missing", hint)


def _step(tool, cmd, what, lock):
    """Runs one cmake step with its output captured; on failure prints its tail and exits 2."""
    if lock and shutil.which("flock"):
        cmd = ["flock", LOCK] + cmd
    try:
        r = subprocess.run(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    except OSError as e:  # the program vanished between the PATH check and here
        fail(tool, f"{what}: {e}")
    if r.returncode != 0:
        sys.stderr.write("\n".join(r.stdout.splitlines()[-TAIL_LINES:]) + "\n")
        fail(tool, f"{what} failed (cmake's output above)")


def ensure_built(tool, targets, preset="release", build_dir=None, lock=False, jobs=None):
    """Configures the preset's tree if it has no build.ninja and builds `targets`
    (the whole tree when empty); returns the tree's path. `build_dir` names a
    tree of one's own, which must be configured already. `lock` serialises
    with the other builds through the shared lock file (for tools whose callers
    do not hold it themselves)."""
    tree = os.path.abspath(build_dir) if build_dir else tree_of(preset)
    require_programs(tool, PRESET_PROGRAMS.get(preset, ["cmake", "ninja"]))
    if not os.path.isfile(os.path.join(tree, "build.ninja")):
        if tree != tree_of(preset):
            fail(tool, f"{tree} is not a configured build tree (no build.ninja)",
                 f"configure it (cmake -S {ROOT} -B {tree} -G Ninja) or leave the build-folder option out")
        print(f"{tool}: configuring build/{preset} (cmake --preset {preset}) ...", file=sys.stderr, flush=True)
        _step(tool, ["cmake", "--preset", preset], f"configuring build/{preset}", lock)
    cmd = ["cmake", "--build", tree] + (["-j", str(jobs)] if jobs else []) + (["--target"] + list(targets) if targets else [])
    _step(tool, cmd, f"building {' '.join(targets) if targets else 'everything'} in {os.path.relpath(tree, ROOT)}", lock)
    return tree


def main():
    p = argparse.ArgumentParser(description="Build what a shell entry point needs; exit 2 with what to run if it cannot.")
    p.add_argument("--tool", required=True, help="the name the messages carry (e.g. tools/bench)")
    p.add_argument("--preset", default="release", choices=sorted(PRESET_PROGRAMS))
    p.add_argument("--lock", action="store_true", help="build under the shared build lock")
    p.add_argument("targets", nargs="*")
    a = p.parse_args()
    ensure_built(a.tool, a.targets, a.preset, lock=a.lock)


if __name__ == "__main__":
    main()
