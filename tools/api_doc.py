"""docs/api.md from the docstrings of the public API (sins_fmu.api and sins_fmu.runs.Run).

    python tools/api_doc.py            # rewrites docs/api.md
    python tools/api_doc.py --check    # exit 1 if docs/api.md differs (tests/docs/test_api_doc.py)
"""

from __future__ import annotations

import argparse
import inspect
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

import sins_fmu  # noqa: E402
from sins_fmu import api, runs  # noqa: E402

DOC = ROOT / "docs" / "api.md"
HEADER = """# Python API

Generated from the docstrings by `python tools/api_doc.py` (a test checks that this page and the
docstrings agree). Import everything from `sins_fmu`:

```python
import sins_fmu

summary = sins_fmu.run("ssp/loop.ssp", stop_time=60.0, out_dir="results/loop_60s", plots=False)
print(summary["final"]["horizontal_m"])
```

Everything else in the package is internal. Version: `sins_fmu.__version__`.
"""


def _section(doc: str) -> str:
    """numpydoc -> Markdown: section titles in bold, parameter lines as list items."""
    lines = inspect.cleandoc(doc).splitlines()
    out, i, section = [], 0, ""
    while i < len(lines):
        line = lines[i]
        if i + 1 < len(lines) and re.fullmatch(r"-{3,}", lines[i + 1].strip()) and line.strip():
            while out and out[-1] == "":
                out.pop()
            section = line.strip()
            out += ["", f"**{section}**", ""]
            i += 2
            continue
        m = re.fullmatch(r"(\S[^:]*?) : (.+)", line) or re.fullmatch(r"(\S[^:]*?) :", line)
        if m and section:
            out.append(f"- `{m.group(1)}`" + (f" : {m.group(2)}" if m.lastindex == 2 else ""))
        elif section in ("Returns", "Raises") and line.strip() and not line.startswith(" "):
            out.append(f"- `{line.strip()}`")     # a type on its own line
        elif line.startswith("    ") and section:
            out.append("  " + line.strip())
        else:
            out.append(line)
        i += 1
    return "\n".join(out).strip() + "\n"


def render() -> str:
    parts = [HEADER]
    for name in api.__all__:
        fn = getattr(sins_fmu, name)
        parts.append(f"## `sins_fmu.{name}{inspect.signature(fn)}`\n\n{_section(fn.__doc__)}")
    parts.append(f"## `sins_fmu.Run`\n\n{_section(runs.Run.__doc__)}\n{_section(runs.__doc__)}")
    return "\n".join(parts).rstrip() + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--check", action="store_true", help="compare instead of writing")
    args = ap.parse_args(argv)
    text = render()
    if args.check:
        ok = DOC.is_file() and DOC.read_text() == text
        print("docs/api.md is up to date" if ok else "docs/api.md differs: run python tools/api_doc.py")
        return 0 if ok else 1
    DOC.write_text(text)
    print(f"wrote {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
