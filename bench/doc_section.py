"""Replaces the block between <!-- NAME:begin --> and <!-- NAME:end --> of a
Markdown file with a new one (appends it when absent); used by the bench
scripts to keep docs/performance.md current.  argv: DOC NAME SECTION_FILE"""
import re
import sys

doc_path, name, section_path = sys.argv[1:4]
try:
    doc = open(doc_path).read()
except FileNotFoundError:
    doc = "# Performance\n\nEvery figure here is produced by a script in `bench/`; rerun it to check.\n"
section = open(section_path).read()
pattern = rf"<!-- {name}:begin -->.*?<!-- {name}:end -->\n?"
if re.search(pattern, doc, flags=re.S):
    doc = re.sub(pattern, lambda m: section, doc, flags=re.S)
else:
    doc = doc.rstrip("\n") + "\n\n" + section
open(doc_path, "w").write(doc)
