#!/usr/bin/env python3
"""The entry points on a machine that cannot build yet: each says what to run
(scripts/install-deps) and exits 2, with no Python traceback. Two machines are
faked through PATH, so no build tree is touched: one without cmake (nothing
installed), one whose cmake fails as a configure with a library missing does."""
import os
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# What the shell entry points need besides the build programs. Not flock: a
# tool that builds under the shared lock then fails at once instead of
# waiting for whoever holds it.
SHELL_TOOLS = ["bash", "env", "dirname", "sed", "cat"]
FAILING_CMAKE = "#!/bin/sh\necho 'CMake Error at CMakeLists.txt:9 (find_package): Could NOT find Eigen3' >&2\nexit 1\n"
failures = 0


def check(ok, what):
    global failures
    print(("ok   " if ok else "FAIL ") + what)
    failures += 0 if ok else 1


def fake_path(tmp, name, programs):
    """A PATH folder holding python3 and the shell tools, plus `programs` (name: script text)."""
    d = os.path.join(tmp, name)
    os.makedirs(d)
    os.symlink(sys.executable, os.path.join(d, "python3"))
    for t in SHELL_TOOLS:
        for base in ("/usr/bin", "/bin"):
            if os.path.exists(os.path.join(base, t)):
                os.symlink(os.path.join(base, t), os.path.join(d, t))
                break
    for prog, text in programs.items():
        with open(os.path.join(d, prog), "w") as f:
            f.write(text)
        os.chmod(os.path.join(d, prog), 0o755)
    return d


def expect_hint(cmd, path, what, hint="scripts/install-deps"):
    env = dict(os.environ, PATH=path)
    try:
        r = subprocess.run(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                           timeout=120)
    except subprocess.TimeoutExpired:
        check(False, f"{what}: ended within 120 s")
        return
    ok = r.returncode == 2 and hint in r.stderr and "Traceback" not in r.stderr + r.stdout
    check(ok, f"{what}: exit 2 and '{hint}', no traceback")
    if not ok:
        print(f"  exit {r.returncode}\n  stderr: {r.stderr[-1500:]}")


def main():
    with tempfile.TemporaryDirectory(prefix="magstride-fresh-") as tmp:
        bare = fake_path(tmp, "bare", {})
        ok_prog = "#!/bin/sh\nexit 0\n"
        broken = fake_path(tmp, "broken", {"cmake": FAILING_CMAKE, "ninja": ok_prog, "c++": ok_prog})
        py = sys.executable
        tool = lambda name, *a: [py, os.path.join(ROOT, "tools", name)] + list(a)
        expect_hint(tool("accuracy", "straight59", "--seeds", "1"), bare, "tools/accuracy without cmake")
        expect_hint(tool("accuracy", "straight59", "--seeds", "1"), broken, "tools/accuracy, cmake failing")
        expect_hint(tool("accuracy", "straight59", "--build-dir", os.path.join(tmp, "none")), broken,
                    "tools/accuracy, --build-dir not configured", "not a configured build tree")
        expect_hint(tool("budgets", "--json"), bare, "tools/budgets without qemu or cmake")
        expect_hint(tool("soak", "--hours", "0.01"), bare, "tools/soak without cmake")
        expect_hint(tool("soak", "--hours", "0.01"), broken, "tools/soak, cmake failing")
        # tools/figures plots with matplotlib, which Debian's python3 has.
        plot_py = "/usr/bin/python3" if os.path.exists("/usr/bin/python3") else py
        expect_hint([plot_py] + tool("figures", "--out", os.path.join(tmp, "fig"))[1:], bare,
                    "tools/figures without cmake")
        expect_hint(tool("stance-compass", "--seeds", "1"), bare, "tools/stance-compass without cmake")
        expect_hint(tool("bench-calib"), bare, "tools/bench-calib without cmake")
        expect_hint(["bash", os.path.join(ROOT, "tools", "bench")], bare, "tools/bench without cmake")
        data = os.path.join(ROOT, "..", "shared", "data", "openshoe")
        if os.path.isdir(data):
            expect_hint(tool("compare-sim-real", "--seeds", "1"), bare, "tools/compare-sim-real without cmake")
    print(f"fresh_machine_entry_points: {'all passed' if failures == 0 else f'{failures} failed'}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
