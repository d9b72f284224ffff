"""``python -m bench``: the benchmark runner (:func:`bench.run.main`)."""

from bench.run import main

raise SystemExit(main())
