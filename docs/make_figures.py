"""Regenerate the figures of the documentation (``docs/figures/``) with the package's own code.

    python docs/make_figures.py            # every figure (about a minute on 2 cores)
    python docs/make_figures.py fig2 fig3  # only these

Each figure is drawn by the function that the command line and the notebooks use, on the paper's
setup: Fig. 2 (M = 4) as ``symplatoon reproduce`` writes it, Fig. 3 and Fig. 4 from the nonlinear
simulator (``reproduce_figures``' runs, the paper's 20 placements per point), the split study
(``plot_splits``, M = 2..10) and the delay chart (``critical_rate_chart``). The optimized-rates
figure comes from the stored tables, drawn by ``examples/optimal_rates.py --plot``.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import matplotlib  # noqa: E402

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[1]
FIGURES = ROOT / "docs" / "figures"


def fig2() -> None:
    """Fig. 2(a): the aggregate magnitudes of CACC, MPF(4) and MSL(4) at p = 10 .. 90 %."""
    from symplatoon import StringStabilityAnalysis, Topology, fig2_panel
    from symplatoon._files import save_figure

    analyses = [StringStabilityAnalysis(Topology.cacc()), StringStabilityAnalysis(Topology.mpf(4)),
                StringStabilityAnalysis(Topology.msl(4))]
    save_figure(fig2_panel(analyses, 4), FIGURES / "fig2_M4.png", dpi=130)


def fig3() -> None:
    """Fig. 3: velocity fields of CACC, MPF(6), MSL(6) at 10 % and 20 %, one shared color scale."""
    from symplatoon import figure3, figure3_runs
    from symplatoon._files import save_figure

    save_figure(figure3(figure3_runs(seed=0)), FIGURES / "fig3.png")


def fig4() -> None:
    """Fig. 4: SD and MAD against the penetration rate, 20 placements per point."""
    from symplatoon import figure4, figure4_runs, figure4_summary
    from symplatoon._files import save_figure

    save_figure(figure4(figure4_summary(figure4_runs(placements=20, seed=0))), FIGURES / "fig4.png")


def splits() -> None:
    """The split study: the critical rate against the split a + b = M - 1, M = 2..10."""
    from symplatoon import plot_splits, split_study
    from symplatoon._files import save_figure

    save_figure(plot_splits([split_study(m) for m in range(2, 11)]), FIGURES / "splits.png")


def delay_chart() -> None:
    """The critical rate against the reaction time tau = 0 .. 1.2 s, MPF and MSL at M = 4, 6, 8 and CACC."""
    from symplatoon import Topology, critical_rate_chart
    from symplatoon._files import save_figure

    topologies = [Topology.mpf(m) for m in (4, 6, 8)] + [Topology.msl(m) for m in (4, 6, 8)] + [Topology.cacc()]
    chart = critical_rate_chart(topologies, [round(0.1 * k, 1) for k in range(13)], scan=26)  # notebook 09's grid
    save_figure(chart.plot().figure, FIGURES / "delay_chart.png")


def optimal_rates() -> None:
    """The optimized critical rates from the stored tables (``docs/optimal_rates/``)."""
    subprocess.run([sys.executable, str(ROOT / "examples" / "optimal_rates.py"), "--plot"], check=True, cwd=ROOT)


FIGURE_MAKERS = {"fig2": fig2, "fig3": fig3, "fig4": fig4, "splits": splits, "delay_chart": delay_chart,
                 "optimal_rates": optimal_rates}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("figures", nargs="*", choices=[[], *FIGURE_MAKERS], metavar="FIGURE",
                        help=f"figures to draw (default all): {', '.join(FIGURE_MAKERS)}")
    names = parser.parse_args(argv).figures or list(FIGURE_MAKERS)
    FIGURES.mkdir(parents=True, exist_ok=True)
    for name in names:
        FIGURE_MAKERS[name]()
        print(f"wrote {name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
