"""Every file the build and the tests use comes from a Debian package that
scripts/setup.sh installs, directly or as a hard dependency.

A package that is on the machine only because something else pulled it in (a
Recommends, an earlier experiment, CI's image) works here and breaks a bare
Debian 12: the trap of libdnnl-dev's CMake config, which needs OpenCL that
nothing installs. This check lists, for every header, library, CMake file and
Python module the build and tests use, the package that owns it (dpkg's file
lists), and fails for each owner that is neither in the setup list nor in the
Depends/Pre-Depends closure of that list (no Recommends: setup.sh installs
with --no-install-recommends).

What is used, read from a configured and built tree:
  headers          ninja's dependency log (every header of every object)
  libraries        the link commands (absolute paths and -l names)
  CMake files      every file the configure step read (build.ninja's rerun
                   rule) and the files CMakeCache.txt records as found
  Python modules   the imports of the project's Python scripts, resolved by
                   the interpreter the tests call (/usr/bin/python3)
"""
import argparse
import ast
import glob
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PYTHON = "/usr/bin/python3"


def setup_packages(setup_sh):
    """The PACKAGES=( ... ) list of scripts/setup.sh, comments removed."""
    text = open(setup_sh).read()
    m = re.search(r"^PACKAGES=\((.*?)^\)", text, re.S | re.M)
    if not m:
        sys.exit(f"check-packages: no PACKAGES=( ... ) list in {setup_sh}")
    words = []
    for line in m.group(1).splitlines():
        words += line.split("#", 1)[0].split()
    return words


def dpkg_status():
    """Installed packages: name -> (dependency groups, provided names)."""
    out = subprocess.run(
        ["dpkg-query", "-W", "-f", "${db:Status-Abbrev}\t${Package}\t${Depends}, ${Pre-Depends}\t${Provides}\n"],
        check=True, capture_output=True, text=True).stdout
    installed, provides = {}, {}
    for line in out.splitlines():
        status, name, deps, prov = line.split("\t")
        if not status.startswith("ii"):
            continue
        groups = []
        for group in deps.split(","):
            alts = [re.sub(r"[:(].*", "", a).strip() for a in group.split("|")]
            alts = [a for a in alts if a]
            if alts:
                groups.append(alts)
        installed[name] = groups
        for p in prov.split(","):
            p = re.sub(r"[:(].*", "", p).strip()
            if p:
                provides.setdefault(p, []).append(name)
    return installed, provides


def closure(roots, installed, provides):
    """Packages apt installs for roots (hard dependencies only)."""
    seen, todo = set(), list(roots)
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        for alts in installed.get(name, []):
            # apt takes the first alternative that can be had; of those on
            # this machine, the first installed (or provided) one.
            for a in alts:
                targets = ([a] if a in installed else []) + provides.get(a, [])
                if targets:
                    todo += targets
                    break
    return seen


def file_owners():
    """Path -> owning package, from dpkg's file lists."""
    owners = {}
    for lst in glob.glob("/var/lib/dpkg/info/*.list"):
        pkg = os.path.basename(lst)[:-5].split(":")[0]
        with open(lst, errors="replace") as f:
            for line in f:
                owners.setdefault(line.rstrip("\n"), pkg)
    return owners


def owner_of(path, owners):
    """The package owning path, through /usr-merge aliases and symlinks."""
    candidates = [os.path.normpath(path), os.path.realpath(path)]
    for c in list(candidates):
        if c.startswith("/usr/lib/") or c.startswith("/usr/bin/") or c.startswith("/usr/sbin/"):
            candidates.append(c[4:])
        elif c.startswith("/lib/") or c.startswith("/bin/") or c.startswith("/sbin/"):
            candidates.append("/usr" + c)
    for c in candidates:
        if c in owners:
            return owners[c]
    return None


def ninja(build, *args):
    return subprocess.run(["ninja", "-C", build, "-t", *args], check=True, capture_output=True,
                          text=True).stdout


def used_files(build):
    """(kind, absolute path) of everything outside the project the build uses."""
    inside = (ROOT + os.sep, os.path.abspath(build) + os.sep)
    used = set()
    for line in ninja(build, "deps").splitlines():
        if line.startswith("    "):
            p = line.strip()
            if p.startswith("/") and not p.startswith(inside):
                used.add(("header", os.path.normpath(p)))
    gxx = "g++"
    for cmd in ninja(build, "commands").splitlines():
        if " -c " in cmd or " -o " not in cmd:
            continue
        for tok in cmd.split():
            if tok.startswith("/") and re.search(r"\.(so(\.[0-9]+)*|a)$", tok) and not tok.startswith(inside):
                used.add(("library", tok))
            elif tok.startswith("-l") and len(tok) > 2:
                for ext in (".so", ".a"):
                    p = subprocess.run([gxx, f"-print-file-name=lib{tok[2:]}{ext}"], capture_output=True,
                                       text=True).stdout.strip()
                    if p.startswith("/"):
                        used.add(("library", os.path.normpath(p)))
                        break
    # Every file CMake read while configuring: the inputs of the rule that
    # reruns it.
    rerun = re.search(r"^build build\.ninja: RERUN_CMAKE[^|]*\|(.*?)(?<!\$)\n", open(
        os.path.join(build, "build.ninja")).read(), re.S | re.M)
    for tok in (rerun.group(1).replace("$\n", " ").split() if rerun else []):
        if tok.startswith("/") and not tok.startswith(inside):
            used.add(("cmake", os.path.normpath(tok)))
    # What find_path/find_library found (headers and libraries not otherwise
    # on a command line, e.g. a library only a CMake config looks for).
    for line in open(os.path.join(build, "CMakeCache.txt")):
        m = re.match(r"^([^#/][^:]*):(PATH|FILEPATH)=(/.*)$", line.strip())
        if m and not m.group(3).startswith(inside) and not m.group(1).startswith("CMAKE_") \
                and os.path.isfile(m.group(3)):
            used.add(("cmake", m.group(3)))
    return used


def python_modules():
    """Third-party modules imported by the project's Python files."""
    names = set()
    for py in glob.glob(os.path.join(ROOT, "**", "*.py"), recursive=True):
        if os.sep + "build" in py[len(ROOT):]:
            continue
        for node in ast.walk(ast.parse(open(py).read(), py)):
            if isinstance(node, ast.Import):
                names.update(a.name.split(".")[0] for a in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    local = {os.path.splitext(os.path.basename(p))[0]
             for p in glob.glob(os.path.join(ROOT, "**", "*.py"), recursive=True)}
    names -= local
    probe = ("import importlib.util, sys\n"
             "for n in sys.argv[1:]:\n"
             "    s = importlib.util.find_spec(n)\n"
             "    print(n, s.origin if s and s.origin else '-')\n")
    out = subprocess.run([PYTHON, "-c", probe, *sorted(names)], check=True, capture_output=True,
                         text=True).stdout
    used, missing = set(), []
    for line in out.splitlines():
        name, origin = line.split(" ", 1)
        if origin == "-":
            missing.append(name)
        elif origin not in ("built-in", "frozen"):
            used.add(("python", origin))
    return used, missing


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--build", default=os.path.join(ROOT, "build"), help="configured and built tree")
    ap.add_argument("--setup", default=os.path.join(ROOT, "scripts", "setup.sh"), help="setup script to read")
    ap.add_argument("--verbose", action="store_true", help="list every package and one file it provides")
    a = ap.parse_args()

    listed = setup_packages(a.setup)
    installed, provides = dpkg_status()
    failures = [f"'{p}' is in the setup list but not installed: run scripts/setup.sh" for p in listed
                if p not in installed]
    allowed = closure(listed, installed, provides)
    owners = file_owners()
    used = used_files(a.build)
    py_used, py_missing = python_modules()
    used |= py_used
    failures += [f"Python module '{m}' is imported but {PYTHON} cannot find it" for m in py_missing]

    by_package, unowned = {}, []
    for kind, path in sorted(used):
        pkg = owner_of(path, owners)
        if pkg is None:
            unowned.append((kind, path))
        else:
            by_package.setdefault(pkg, []).append((kind, path))
    for kind, path in unowned:
        failures.append(f"{kind} {path} belongs to no Debian package: install it from one and add that to setup.sh")
    for pkg, files in sorted(by_package.items()):
        kind, path = files[0]
        how = "listed" if pkg in listed else ("dependency" if pkg in allowed else "NOT INSTALLED BY SETUP")
        if a.verbose or how.startswith("NOT"):
            print(f"{pkg:32s} {how:24s} {len(files):5d} files, e.g. {kind} {path}")
        if how.startswith("NOT"):
            failures.append(f"package '{pkg}' provides {len(files)} used files (e.g. {kind} {path}) but setup.sh "
                            f"neither lists it nor installs it as a dependency: add it to PACKAGES in scripts/setup.sh")
    print(f"check-packages: {len(used)} used files from {len(by_package)} packages; "
          f"{len(listed)} listed in setup.sh, {len(allowed)} with their dependencies")
    for f in failures:
        print("check-packages: " + f, file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
