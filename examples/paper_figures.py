"""The paper's Fig. 4 (the contact force against its 100 N target) and a study of the observer
gain γ, from Python.

    target/py/bin/python examples/paper_figures.py [--out DIR]

Writes DIR/fig4-contact-force.png and DIR/gamma-study.png (default recordings/python) and
prints the γ study's table. Runs headless (matplotlib's Agg backend).
"""

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

import pac_cosim as pc  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def fig4(scenario: pc.Scenario, out: Path) -> Path:
    table, summary = pc.run(scenario)
    target = summary["target"]
    fig, ax = plt.subplots(figsize=(8, 4))
    ax.plot(table["t"], table["y"], lw=0.8, label="y, contact force")
    ax.axhline(target, color="k", ls="--", lw=0.8, label=f"y_d = {target:g} N")
    ax.set(xlabel="t (s)", ylabel="contact force (N)", title="Contact force (the paper's Fig. 4)")
    ax.legend(loc="lower right")
    path = out / "fig4-contact-force.png"
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return path


def gamma_study(scenario: pc.Scenario, gammas, out: Path) -> pd.DataFrame:
    rows, traces = [], {}
    for g in gammas:
        s = scenario.with_({"observer.gamma": g})
        d = pc.design(s)
        r = pc.run(s)
        t = r.table
        window = t[t["t"] >= r.summary["from"]]
        error = (window["z1"] - window["zhat1"]).abs().max()
        rows.append(
            {
                "gamma": g,
                "certified": d.certificate["certified"],
                "contraction": d.certificate["contraction"],
                "Fm (N)": r.summary["mean"],
                "sigma (N)": r.summary["std"],
                "max |x1 - x1_hat| (m)": error,
            }
        )
        traces[g] = t
    study = pd.DataFrame(rows).set_index("gamma")
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for g, t in traces.items():
        top.semilogy(t["t"], (t["z1"] - t["zhat1"]).abs(), lw=0.8, label=f"γ = {g:g}")
        bottom.plot(t["t"], t["y"], lw=0.8, label=f"γ = {g:g}")
    top.set(ylabel="|x1 − x̂1| (m)", title="Observer gain γ: estimation error and contact force")
    bottom.set(xlabel="t (s)", ylabel="contact force (N)")
    top.legend(loc="upper right")
    path = out / "gamma-study.png"
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)
    return study


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--out", type=Path, default=REPO / "recordings" / "python")
    p.add_argument("--scenario", type=Path, default=REPO / "scenarios" / "paper.toml")
    p.add_argument("--gammas", type=float, nargs="+", default=[7.5, 10, 20, 40])
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    scenario = pc.Scenario.load(args.scenario)
    print(f"wrote {fig4(scenario, args.out)}")
    study = gamma_study(scenario, args.gammas, args.out)
    print(study.to_string())
    print(f"wrote {args.out / 'gamma-study.png'}")


if __name__ == "__main__":
    main()
