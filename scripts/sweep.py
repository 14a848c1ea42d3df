#!/usr/bin/env python3
"""Parameter sweeps and Monte Carlo runs of the ShellConveyor FMU on Dask.

  .venv/bin/python scripts/sweep.py --grid f=0.02:0.8:9 m_conveyor=147.75,591 \
      pG_mean=3e6:4.6e6:5 --out out/sweep
  .venv/bin/python scripts/sweep.py --sample f=uniform:0.05:0.75 --runs 2000 --seed 1
  .venv/bin/python scripts/sweep.py --help

Writes DIR/sweep.parquet (one row per run: the inputs under their FMU
variable names, the metrics, ok/error, the FMU's GUID and version) and heat
maps or line plots (grid) or histograms and bands (Monte Carlo). The runs go
to the native runner (scripts/study-runner, built with the FMU) unless
--runner python. The code is in scripts/studies/.
"""

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from studies.cli import main  # noqa: E402

if __name__ == "__main__":
    sys.exit(main())
