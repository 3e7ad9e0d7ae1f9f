import importlib
import inspect
import pkgutil
import sys
from pathlib import Path

here = Path(__file__).parent
available = sorted(m.name[len("bench_"):] for m in pkgutil.iter_modules([str(here)]) if m.name.startswith("bench_"))
#: Run only when named: the soak takes about an hour at its defaults; the report writes
#: docs/results.md and the README's summary from stored results.
ON_REQUEST = ("report", "soak")
arguments = sys.argv[1:]
split = next((i for i, a in enumerate(arguments) if a.startswith("-")), len(arguments))
names, options = arguments[:split], arguments[split:]
if options and len(names) != 1:
    sys.exit(f"options ({' '.join(options)}) need exactly one benchmark name, e.g. python -m benchmarks soak --episodes 5")
unknown = [n for n in names if n not in available]
if unknown:
    sys.exit(f"unknown benchmark(s) {unknown}; available: {available}")
if not names:
    names = [n for n in available if n not in ON_REQUEST]
    print(f"(not run unless named: {', '.join(ON_REQUEST)})")
for name in names:
    print(f"\n=== benchmark: {name} ===", flush=True)
    module = importlib.import_module(f"benchmarks.bench_{name}")
    if options and not inspect.signature(module.main).parameters:
        print(f"error: the {name} benchmark takes no options (got {' '.join(options)})", file=sys.stderr)
        sys.exit(2)
    module.main(options) if options else module.main()
