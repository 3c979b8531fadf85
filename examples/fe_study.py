"""The active pantograph on finite-element lines across speeds, and its robustness to what the
line's data does not source: the study of docs/MODELS.md, "Across lines and speeds".

    target/py/bin/python examples/fe_study.py [--speeds 250:320:5] [--out DIR]
    target/py/bin/python examples/fe_study.py --robustness [--speed 300] [--draws 6]

The lines: the shipped EN 50318 line (scenarios/en50318/catenary.toml) and three generated
from it with the contact-wire and messenger tensions and the span length changed (the dropper
positions scale with the span, rounded to the mesh's 0.5 m). Each is run as
scenarios/fe-active-300kmh.toml runs the shipped one: the same pantograph, actuator, sensors and
catenary-aware design, from the first interior support, evaluated over spans 5-6. The speed is
only the route: one scenario per line, designed again at each speed by the tool.

Each point is `orchestrator compare` (pac_cosim.compare): controlled against passive σ, the
floor estimate (the smallest σ any command within the actuator's range could leave, by band),
the gap between them, saturation, contact loss and Fm. Writes DIR/fe-study.csv and
DIR/fe-study.png (default recordings/fe-study); with --robustness, DIR/fe-robustness.csv.
"""

import argparse
import math
import random
import re
import tomllib
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

import pac_cosim as pc  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
SCENARIO = REPO / "scenarios" / "fe-active-300kmh.toml"
LINE = REPO / "scenarios" / "en50318" / "catenary.toml"

#: (name, contact-wire tension N, messenger tension N, span m). The first is the shipped line.
LINES = [
    ("shipped 20/16 kN, 60 m", 20000.0, 16000.0, 60.0),
    ("stiff 27/21 kN, 60 m", 27000.0, 21000.0, 60.0),
    ("25/14 kN, 55 m", 25000.0, 14000.0, 55.0),
    ("20/18 kN, 65 m", 20000.0, 18000.0, 65.0),
]


def _find(lines, section, key):
    """The index of `key = ...` in `[section]` (the top level for section "")."""
    current = ""
    for i, line in enumerate(lines):
        header = re.match(r"^\[([^\]]+)\]\s*(#.*)?$", line)
        if header:
            current = header.group(1)
        elif current == section and re.match(rf"^{re.escape(key)}\s*=", line):
            return i
    raise KeyError(f"[{section}] {key} not in the line file")


def set_key(text, section, key, value):
    """`key = value` in `[section]` of a TOML text, the line's comment kept."""
    lines = text.split("\n")
    i = _find(lines, section, key)
    m = re.match(rf"^({re.escape(key)}\s*=\s*)([^#]*?)(\s*(#.*)?)$", lines[i])
    lines[i] = m.group(1) + value + m.group(3)
    return "\n".join(lines)


def value(text, section, key):
    """`key` of `[section]` (the top level for section "") as the TOML reader reads it."""
    data = tomllib.loads(text)
    return (data[section] if section else data)[key]


def line_text(base, contact, messenger, span):
    shipped_span = value(base, "geometry", "span_length")
    droppers = value(base, "geometry", "dropper_positions")
    scaled = [round(x * span / shipped_span * 2.0) / 2.0 for x in droppers]
    text = set_key(base, "geometry", "span_length", repr(span))
    text = set_key(text, "geometry", "dropper_positions", "[" + ", ".join(repr(x) for x in scaled) + "]")
    text = set_key(text, "contact_wire", "tension", repr(contact))
    return set_key(text, "messenger", "tension", repr(messenger))


def on_line(base, text, span, kmh=300.0):
    """The fe-active scenario on a line of span `span`: from its first interior support, spans
    2-4 to settle, spans 5-6 evaluated (EN 50318's window)."""
    v = kmh / 3.6
    steps = lambda d: round(d / v / 0.001) * 0.001
    return base.with_(
        {
            "catenary.fe_data": text,
            "train.speed_points": [[span, kmh]],
            "simulation.duration": steps(5 * span),
            "simulation.evaluate_from": math.ceil((3 * span) / v / 0.001 - 1e-9) * 0.001,
        }
    )


def figures(df):
    """One compare result (a controlled and a passive line) as the study's row."""
    row = df.attrs["rows"][0]
    c, p = row["controlled"], row["passive"]
    ratio = c["std"] / p["std"]
    floor = row["typical_floor"] / p["std"] if row["typical_floor"] is not None else float("nan")
    return {
        "passive σ (N)": p["std"],
        "controlled σ (N)": c["std"],
        "ratio": ratio,
        "floor estimate": floor,
        "gap": ratio - floor,
        "saturated (%)": c["saturation_percent"],
        "loss controlled (%)": c["contact_loss_percent"],
        "loss passive (%)": p["contact_loss_percent"],
        "Fm (N)": c["mean"],
        "min (N)": c["min"],
    }


def study(base, shipped, speeds):
    rows = []
    for name, contact, messenger, span in LINES:
        scenario = on_line(base, line_text(shipped, contact, messenger, span), span)
        for kmh in speeds:
            r = figures(pc.compare(scenario, speeds=[kmh], progress=False))
            rows.append({"line": name, "km/h": kmh, **r})
            print(f"{name:>24} {kmh:5.0f} km/h: ratio {r['ratio']:.3f}, floor {r['floor estimate']:.3f}, gap {r['gap']:+.3f}", flush=True)
    return pd.DataFrame(rows)


def plot(df, path):
    fig, ax = plt.subplots(figsize=(9, 5))
    for i, (name, part) in enumerate(df.groupby("line", sort=False)):
        color = f"C{i}"
        ax.plot(part["km/h"], part["ratio"], "o-", color=color, label=f"{name}: controlled / passive σ")
        ax.plot(part["km/h"], part["floor estimate"], "--", color=color, label=f"{name}: floor estimate")
    ax.axhline(0.7, color="k", lw=0.8, ls=":")
    ax.set(xlabel="train speed (km/h)", ylabel="× passive σ", title="Catenary-aware design against the floor estimate, by line")
    ax.legend(fontsize=7, ncol=2)
    fig.savefig(path, dpi=120, bbox_inches="tight")
    plt.close(fig)


def unsourced(text):
    """The line file's `unsourced` keys, as (section, key, value)."""
    out = []
    for name in tomllib.loads(text)["unsourced"]:
        section, _, key = name.rpartition(".")
        out.append((section, key, float(value(text, section, key))))
    return out


def with_values(text, values):
    for (section, key), value in values.items():
        text = set_key(text, section, key, repr(value))
    return text


def robustness(base, shipped, kmh, draws, seed):
    params = unsourced(shipped)
    cases = [("nominal", {})]
    for section, key, value in params:
        for f in (0.8, 1.2):
            cases.append((f"{section + '.' if section else ''}{key} ×{f}", {(section, key): value * f}))
    rng = random.Random(seed)
    for i in range(draws):
        cases.append((f"joint draw {i + 1}", {(s, k): v * rng.uniform(0.8, 1.2) for s, k, v in params}))
    rows = []
    for name, values in cases:
        scenario = on_line(base, with_values(shipped, values), 60.0, kmh)
        d = pc.design(scenario)
        r = figures(pc.compare(scenario, progress=False))
        rows.append({"case": name, "stable at rest": bool(d.at_rest and d.at_rest["stable"]), **r})
        print(f"{name:>40}: ratio {r['ratio']:.3f}, loss {r['loss controlled (%)']:.2f} %, stable {rows[-1]['stable at rest']}", flush=True)
    return pd.DataFrame(rows)


def grid(text):
    lo, hi, step = (float(x) for x in text.split(":"))
    n = int(round((hi - lo) / step))
    return [lo + i * step for i in range(n + 1)]


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--speeds", type=grid, default=grid("250:320:5"))
    p.add_argument("--out", type=Path, default=REPO / "recordings" / "fe-study")
    p.add_argument("--robustness", action="store_true")
    p.add_argument("--speed", type=float, default=300.0)
    p.add_argument("--draws", type=int, default=6)
    p.add_argument("--seed", type=int, default=1)
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    base, shipped = pc.Scenario.load(SCENARIO), LINE.read_text()
    pd.set_option("display.width", 200)
    if args.robustness:
        df = robustness(base, shipped, args.speed, args.draws, args.seed)
        df.to_csv(args.out / "fe-robustness.csv", index=False)
        print(df.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
        return
    df = study(base, shipped, args.speeds)
    df.to_csv(args.out / "fe-study.csv", index=False)
    plot(df, args.out / "fe-study.png")
    print(df.to_string(index=False, float_format=lambda x: f"{x:.3f}"))
    print(f"wrote {args.out / 'fe-study.csv'} and {args.out / 'fe-study.png'}")


if __name__ == "__main__":
    main()
