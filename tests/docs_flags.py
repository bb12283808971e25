"""Every flag the documentation shows for a tool is one the tool's parser
knows: the commands in docs/*.md and README.md (in code blocks, with their
continuation lines, and quoted in the text) are read, and each --flag they
use must appear in the --help of that tool (and subcommand).
argv: DOCS_DIR name=EXECUTABLE ..."""
import glob
import os
import re
import subprocess
import sys

docs, exes = sys.argv[1], dict(a.split("=", 1) for a in sys.argv[2:])
helps = {}


def help_text(tool, sub):
    key = (tool, sub)
    if key not in helps:
        cmd = [exes[tool]] + ([sub] if sub else []) + ["--help"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
        if r.returncode != 0:
            sys.exit(f"{' '.join(cmd)} failed: {r.stderr}")
        helps[key] = r.stdout
    return helps[key]


def subcommands(tool):
    text = help_text(tool, None)
    if "Subcommands:" not in text:
        return set()
    part = text.split("Subcommands:")[-1]
    return {m.group(1) for m in re.finditer(r"^\s+([a-z][a-z-]*)\s", part, re.M)}


commands = []
for path in sorted(glob.glob(os.path.join(docs, "*.md"))) + [os.path.join(docs, "..", "README.md")]:
    in_block = False
    pending = None
    for no, line in enumerate(open(path), 1):
        if line.startswith("```"):
            in_block, pending = not in_block, None
            continue
        if not in_block:
            # Commands quoted in the text: `hsure-infer measure --snapshots 2`.
            for span in re.findall(r"`(hsure-(?:data|train|infer|eval|calib)\s[^`]*)`", line):
                tool, _, rest = span.partition(" ")
                if tool in exes:
                    commands.append([f"{os.path.basename(path)}:{no}", tool, rest])
            continue
        text = line.strip()
        if pending is not None:
            pending[2] += " " + text.rstrip("\\")
            if not text.endswith("\\") and not text.startswith("["):
                commands.append(pending)
                pending = None
            continue
        # A command may follow a path, environment settings or a launcher (srun).
        m = re.search(r"(?:^|[\s/])(hsure-(?:data|train|infer|eval|calib))(?![\w.-])(.*)", text)
        if m and m.group(1) in exes:
            pending = [f"{os.path.basename(path)}:{no}", m.group(1), m.group(2).rstrip("\\")]
            if not text.endswith("\\"):
                commands.append(pending)
                pending = None
    if pending is not None:
        commands.append(pending)

failures = []
for where, tool, args in commands:
    subs = subcommands(tool)
    # The first word that names a subcommand (global options may come first).
    sub = next((w for w in args.split() if w in subs), None)
    text = help_text(tool, sub) + (help_text(tool, None) if sub else "")
    for flag in sorted(set(re.findall(r"(?<![\w-])(--[a-z][a-z0-9-]*)", args))):
        if not re.search(rf"(?<![\w-]){re.escape(flag)}(?![\w-])", text):
            failures.append(f"{where}: {tool}{' ' + sub if sub else ''} has no flag {flag}")
print(f"{len(commands)} documented commands checked")
if failures:
    print("\n".join(failures))
    sys.exit(1)
