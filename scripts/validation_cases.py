#!/usr/bin/env python3
"""The validation set of slrkpm and the tables of docs/validation.md made from it.

    scripts/validation_cases.py list SET            the cases of SET (coarse, full): id, then the
                                                    arguments of `slrkpm run` (one case per line)
    scripts/validation_cases.py tables RUNS DOC     rewrite every table of DOC between its
                                                    `<!-- validation:NAME -->` and
                                                    `<!-- /validation:NAME -->` markers from the
                                                    summaries RUNS/<case id>.json
    scripts/validation_cases.py check RUNS DOC SET  render DOC's tables without writing it, and
                                                    fail unless every case of SET has its row

Driven by scripts/validate.sh. Standard library only. The reference values beside the
results (the paper's Table 2, the finite-element radius, the cavity-expansion model) are
literature values, given here once; every slrkpm number in the tables comes from a
summary.json.
"""

import json
import os
import re
import shlex
import sys

TAYLOR = "scenarios/taylor_bar.ron"
PLANE = "scenarios/taylor_bar_plane.ron"
COARSE = "scenarios/taylor_bar_coarse.ron"
COARSE_WALL = "scenarios/taylor_bar_coarse_wall.ron"

SCHEMES = ["Dni", "Snni", "Nsni", "Msnni", "VcSnni", "VcNsni", "VcMsnni"]
LABEL = {
    "Dni": "DNI",
    "Snni": "SNNI",
    "Nsni": "NSNI",
    "Msnni": "MSNNI",
    "VcSnni": "VC-SNNI",
    "VcNsni": "VC-NSNI",
    "VcMsnni": "VC-MSNNI",
}
# Chen, Hillman & Chi (2017), Table 2: radius / height (cm) of the aluminium bar.
PAPER = {
    "Dni": (0.838, 1.660),
    "Snni": (0.839, 1.649),
    "VcMsnni": (0.801, 1.649),
    "VcNsni": (0.775, 1.651),
}
# The converged finite-element reference (CalculiX 2.20, C3D8R quarter model, 6x36 to 12x72
# elements, Richardson-extrapolated; docs/validation.md): footprint radius and final length, cm.
FE_RADIUS = (0.779, 0.006)
FE_LENGTH = (1.633, 0.002)
FE_LABEL = "FEM, converged (CalculiX, tied face)"
SPACINGS = ["0.0005", "0.00033", "0.00028", "0.00025"]
# Kept summaries of a case run with a change `--set` cannot make (a copy of its scenario),
# each shown in its case's table under the case: case id -> [(summary id, label)].
VARIANTS = {
    "plane_Snni_0.00025": [
        # taylor_bar_plane.ron with `unresolved_basis: ConstantBasis(max_condition: 1e3)`.
        ("plane_Snni_0.00025_constant_basis", "SNNI, constant-basis fallback"),
    ],
}


def fe_cell(value):
    return f"{value[0]:.3f} ± {value[1]:.3f}"


def cases(which):
    """(id, scenario, [overrides]) of the set `which`."""
    out = []
    if which == "coarse":
        for k in SCHEMES:
            out.append((f"coarse_{k}", COARSE, [f"discretisation.integration={k}"]))
        for k in ["Snni", "VcNsni", "VcMsnni"]:
            out.append((f"coarse_wall_{k}", COARSE_WALL, [f"discretisation.integration={k}"]))
        out.append(("penetration_coarse", "scenarios/penetration_coarse.ron", []))
        out.append(("perforation_coarse", "scenarios/perforation_coarse.ron", []))
    elif which == "full":
        for k in SCHEMES:
            out.append((f"wall_{k}", TAYLOR, [f"discretisation.integration={k}"]))
        for k in ["Snni", "VcNsni", "VcMsnni"]:
            for h in SPACINGS:
                out.append(
                    (
                        f"plane_{k}_{h}",
                        PLANE,
                        [f"discretisation.integration={k}", f"bodies[bar].spacing={h}"],
                    )
                )
        out.append(("penetration", "scenarios/penetration.ron", []))
        out.append(("perforation", "scenarios/perforation.ron", []))
    else:
        sys.exit(f"unknown set {which!r}: coarse or full")
    return out


def command(case):
    _, scenario, sets = case
    return " ".join(["slrkpm run", scenario] + [f"--set {shlex.quote(s)}" for s in sets])


def load(runs, case_id):
    path = os.path.join(runs, case_id + ".json")
    if not os.path.exists(path):
        return None
    with open(path) as f:
        return json.load(f)


def bar(s):
    return s["metrics"]["bar"]


def energy(s):
    e = s["energy"]
    share = lambda x: 100.0 * x / e["initial_kinetic"]
    text = f"{100 * e['relative_error']:+.2f} %"
    if e["vc_correction_share"] != 0.0:
        text += f" (VC {100 * e['vc_correction_share']:+.2f} %)"
    return text, share(e["last"]["stabilisation"])


def provenance(s):
    return f"{s['commit']}, {s['started'][:10]}"


def status_cell(s):
    if s["status"] == "completed":
        return None
    return f"**{s['status']}** at {1e6 * s['simulated_time']:.1f} µs: {s['error']}"


NOT_RUN = "not yet run"


def paper_cell(paper):
    return f"{paper[0]:.3f} / {paper[1]:.3f}" if paper else ""


def taylor_row(case, s, label, paper=None):
    failed = status_cell(s)
    cells = [label]
    if paper is not None:
        cells.append(paper_cell(paper))
    if failed:
        return cells + [failed] + [""] * 7 + [provenance(s)]
    m = bar(s)
    text, stab = energy(s)
    cells += [
        f"{m['radius_bottom_layer_cm']:.4f}",
        f"{m['radius_max_cm']:.4f}",
        f"{m['height_cm']:.4f}",
        f"{m['face_roughness']:.2f}",
        f"{stab:.2f} %" if s["energy"]["last"]["stabilisation"] != 0.0 else "–",
        text,
        f"{s['steps']:,}",
        f"{s['wall_seconds']:.0f} s",
        provenance(s),
    ]
    return cells


def table(header, rows):
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(r) + " |" for r in rows]
    return "\n".join(lines)


def taylor_wall(runs):
    header = [
        "scheme",
        "paper radius / height (cm)",
        "bottom-layer radius (cm)",
        "farthest node (cm)",
        "height (cm)",
        "face roughness",
        "stabilisation work",
        "energy balance",
        "steps",
        "wall time",
        "commit, date",
    ]
    rows, missing = [], []
    for case in cases("full"):
        cid = case[0]
        if not cid.startswith("wall_"):
            continue
        k = cid[len("wall_"):]
        s = load(runs, cid)
        if s is None:
            missing.append(cid)
            rows.append([LABEL[k], paper_cell(PAPER.get(k, ())), NOT_RUN] + [""] * 8)
            continue
        rows.append(taylor_row(case, s, LABEL[k], PAPER.get(k, ())))
    rows.append([FE_LABEL, "0.742 / 1.652 (paper's FEM)", fe_cell(FE_RADIUS), "", fe_cell(FE_LENGTH), "", "", "", "", "", ""])
    rows.append(["experiment (Wilkins & Guinan 1973)", "– / 1.651", "", "", "1.651", "", "", "", "", "", ""])
    return table(header, rows), missing


def convergence_row(label, h, s):
    head = [label, f"{1e3 * float(h):g}", f"{s['body_nodes']['bar']:,}"]
    failed = status_cell(s)
    if failed:
        return head + [failed] + [""] * 6 + [provenance(s)]
    m = bar(s)
    text, _ = energy(s)
    return head + [
        f"{m['radius_bottom_layer_cm']:.4f}",
        f"{m['radius_max_cm']:.4f}",
        f"{m['height_cm']:.4f}",
        f"{m['face_roughness']:.2f}",
        text,
        f"{s['steps']:,}",
        f"{s['wall_seconds']:.0f} s",
        provenance(s),
    ]


def convergence(runs):
    header = ["scheme", "spacing (mm)", "bar nodes", "bottom-layer radius (cm)", "farthest node (cm)", "height (cm)", "face roughness", "energy balance", "steps", "wall time", "commit, date"]
    rows, missing = [], []
    for case in cases("full"):
        cid = case[0]
        if not cid.startswith("plane_"):
            continue
        _, k, h = cid.split("_")
        for sid, label in [(cid, LABEL[k])] + VARIANTS.get(cid, []):
            s = load(runs, sid)
            if s is None:
                missing.append(sid)
                rows.append([label, f"{1e3 * float(h):g}", "", NOT_RUN] + [""] * 7)
                continue
            if s.get("constant_basis_nodes_max"):
                label += (
                    f": {s['constant_basis_nodes']:,} nodes on Shepard functions at the end,"
                    f" at most {s['constant_basis_nodes_max']:,}"
                )
            rows.append(convergence_row(label, h, s))
    paper = ["Snni", "VcNsni", "VcMsnni"]
    rows.append([
        "Chen et al. (2017), Table 2: " + " / ".join(LABEL[k] for k in paper),
        "0.33 (the same lattice)",
        "",
        " / ".join(f"{PAPER[k][0]:.3f}" for k in paper) + " (measure not stated)",
        "",
        " / ".join(f"{PAPER[k][1]:.3f}" for k in paper),
    ] + [""] * 5)
    rows.append([FE_LABEL, "6×36 to 12×72 elements", "", fe_cell(FE_RADIUS), "", fe_cell(FE_LENGTH)] + [""] * 5)
    return table(header, rows), missing


def taylor_coarse(runs):
    header = ["scheme", "wall", "bottom-layer radius (cm)", "farthest node (cm)", "height (cm)", "face roughness", "stabilisation work", "energy balance", "steps", "wall time", "commit, date"]
    rows, missing = [], []
    for case in cases("coarse"):
        cid = case[0]
        if not cid.startswith("coarse_"):
            continue
        wall = "kernel contact" if cid.startswith("coarse_wall_") else "kinematic plane"
        k = cid.split("_")[-1]
        s = load(runs, cid)
        if s is None:
            missing.append(cid)
            rows.append([LABEL[k], wall, NOT_RUN] + [""] * 8)
            continue
        r = taylor_row(case, s, LABEL[k])
        rows.append([r[0], wall] + r[1:])
    return table(header, rows), missing


def penetration(runs, ids):
    header = ["case", "striking velocity (m/s)", "P/D at the end", "deepest P/D", "cavity expansion P/D", "residual velocity (m/s)", "thick-target residual velocity (m/s)", "perforated", "energy balance", "steps", "wall time", "commit, date"]
    rows, missing = [], []
    for cid in ids:
        s = load(runs, cid)
        if s is None:
            missing.append(cid)
            rows.append([cid, NOT_RUN] + [""] * 10)
            continue
        failed = status_cell(s)
        if failed:
            rows.append([cid, failed] + [""] * 9 + [provenance(s)])
            continue
        p = s["penetration"]
        d = p["depth_over_diameter"]
        deepest = p["max_depth_m"] / p["depth_m"] * d if d is not None and p["depth_m"] else None
        fmt = lambda x, f: "" if x is None else format(x, f)
        text, _ = energy(s)
        rows.append([
            cid,
            f"{p['striking_velocity_m_s']:.0f}",
            fmt(d, ".3f"),
            fmt(deepest, ".3f"),
            fmt(p["cavity_expansion_depth_over_diameter"], ".3f"),
            f"{p['residual_velocity_m_s']:.1f}",
            fmt(p["cavity_expansion_residual_velocity_m_s"], ".1f"),
            "yes" if p["perforated"] else "no",
            text,
            f"{s['steps']:,}",
            f"{s['wall_seconds']:.0f} s",
            provenance(s),
        ])
    return table(header, rows), missing


def readme_taylor(runs):
    """The README's Taylor-bar table: each scheme on the kernel-contact wall beside the
    paper's Table 2 and the converged FE radius."""
    header = ["scheme", "Chen et al. (2017) radius / height", "slrkpm radius: bottom layer / farthest node", "slrkpm height", f"against FE radius {FE_RADIUS[0]}", "energy balance"]
    rows, missing = [], []
    for k in ["Dni", "Snni", "VcSnni", "VcNsni", "VcMsnni"]:
        cid = f"wall_{k}"
        s = load(runs, cid)
        paper = paper_cell(PAPER.get(k, ()))
        if s is None or status_cell(s):
            missing += [cid] if s is None else []
            rows.append([LABEL[k], paper, NOT_RUN if s is None else status_cell(s), "", "", ""])
            continue
        m = bar(s)
        text, _ = energy(s)
        rows.append([
            LABEL[k],
            paper,
            f"{m['radius_bottom_layer_cm']:.3f} / {m['radius_max_cm']:.3f}",
            f"{m['height_cm']:.3f}",
            f"{100 * (m['radius_bottom_layer_cm'] / FE_RADIUS[0] - 1):+.1f} %",
            text,
        ])
    rows.append(["FEM, converged (CalculiX)", "0.742 / 1.652 (their FEM)", fe_cell(FE_RADIUS), fe_cell(FE_LENGTH), "", ""])
    rows.append(["experiment (Wilkins & Guinan 1973)", "– / 1.651", "", "1.651", "", ""])
    return table(header, rows), missing


def readme_penetration(runs):
    """The README's penetration and perforation table: each full-size run beside the
    cavity-expansion reference."""
    header = ["scenario", "result", "cavity-expansion reference", "difference", "energy balance"]
    rows, missing = [], []
    for cid in ["penetration", "perforation"]:
        s = load(runs, cid)
        if s is None or status_cell(s):
            missing += [cid] if s is None else []
            rows.append([f"`{cid}.ron`", NOT_RUN if s is None else status_cell(s), "", "", ""])
            continue
        p = s["penetration"]
        text, _ = energy(s)
        if cid == "penetration":
            got, ref = p["max_depth_m"] / p["depth_m"] * p["depth_over_diameter"], p["cavity_expansion_depth_over_diameter"]
            rows.append([f"`{cid}.ron`: rigid rod into aluminium, {p['striking_velocity_m_s']:.0f} m/s", f"deepest P/D {got:.3f}", f"P/D {ref:.3f} (Forrestal & Luk 1988)", f"{100 * (got / ref - 1):+.1f} %", text])
        else:
            got, ref = p["residual_velocity_m_s"], p["cavity_expansion_residual_velocity_m_s"]
            rows.append([f"`{cid}.ron`: rigid rod through a 1D plate, {p['striking_velocity_m_s']:.0f} m/s", f"residual velocity {got:.1f} m/s", f"{ref:.1f} m/s (thick target)", f"{100 * (got / ref - 1):+.1f} %", text])
    return table(header, rows), missing


def commands(which):
    return "\n".join(f"    {command(c)} --out out/validate/{c[0]}" for c in cases(which))


TABLES = {
    "taylor-wall": taylor_wall,
    "convergence": convergence,
    "taylor-coarse": taylor_coarse,
    "penetration": lambda runs: penetration(runs, ["penetration_coarse", "penetration"]),
    "perforation": lambda runs: penetration(runs, ["perforation_coarse", "perforation"]),
    "readme-taylor": readme_taylor,
    "readme-penetration": readme_penetration,
    "commands-coarse": lambda runs: (commands("coarse"), []),
    "commands-full": lambda runs: (commands("full"), []),
}


# The case ids each table shows a row for.
SHOWS = {
    "taylor-wall": lambda: [c[0] for c in cases("full") if c[0].startswith("wall_")],
    "convergence": lambda: [c[0] for c in cases("full") if c[0].startswith("plane_")],
    "taylor-coarse": lambda: [c[0] for c in cases("coarse") if c[0].startswith("coarse_")],
    "penetration": lambda: ["penetration_coarse", "penetration"],
    "perforation": lambda: ["perforation_coarse", "perforation"],
    "readme-taylor": lambda: [f"wall_{k}" for k in ["Dni", "Snni", "VcSnni", "VcNsni", "VcMsnni"]],
    "readme-penetration": lambda: ["penetration", "perforation"],
}


def render(runs, text):
    """`text` with every marked table rewritten; returns (text, {table: missing case ids})."""
    missing = {}
    for name, make in TABLES.items():
        pattern = re.compile(
            rf"(<!-- validation:{name} -->\n)(.*?)(<!-- /validation:{name} -->)", re.S
        )
        if not pattern.search(text):
            continue
        body, absent = make(runs)
        missing[name] = absent
        text = pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(3), text)
    return text, missing


def main(argv):
    if len(argv) >= 2 and argv[0] == "list":
        for case in cases(argv[1]):
            print(case[0], case[1], *[a for s in case[2] for a in ("--set", s)])
        return 0
    if (len(argv) == 3 and argv[0] == "tables") or (len(argv) == 4 and argv[0] == "check"):
        runs, doc = argv[1], argv[2]
        with open(doc) as f:
            text = f.read()
        new, missing = render(runs, text)
        if argv[0] == "tables":
            with open(doc, "w") as f:
                f.write(new)
            for name, ids in missing.items():
                if ids:
                    print(f"{doc}: table {name}: no summary yet for {', '.join(ids)}")
            return 0
        wanted = {c[0] for c in cases(argv[3])}
        shown = {cid for name in missing for cid in SHOWS.get(name, lambda: [])()}
        lost = sorted({cid for ids in missing.values() for cid in ids} & wanted)
        absent = sorted(wanted - shown)
        if absent or lost:
            print(
                f"{doc}: cases of the {argv[3]} set without a row: {absent + lost}",
                file=sys.stderr,
            )
            return 1
        print(f"{doc}: every table renders; all {len(wanted)} {argv[3]} cases have their rows")
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
