"""The benchmark's markdown tables, from its JSON results."""

import importlib.metadata

_PACKAGES = ("raycast", "open3d", "mitsuba", "drjit", "embreex", "trimesh", "numpy")


def versions():
    """Installed versions of the packages compared (None when absent), and where the
    raycast module was loaded from (an installed package or PYTHONPATH)."""
    import raycast
    found = {"raycast_module": raycast.__file__}
    for package in _PACKAGES:
        try:
            found[package] = importlib.metadata.version(package)
        except importlib.metadata.PackageNotFoundError:
            found[package] = None
    return found


def _mb(row):
    memory = row.get("memory")
    if memory is None:
        return "-"
    if "error" in memory:
        return "failed"
    return f"{memory['peak_bytes'] / 2**20:.0f}"


def _settings(settings):
    return ", ".join(f"{k}={v}" for k, v in settings.items()) or "-"


def markdown(results):
    """Three tables: builds and memory, first hits, inside tests."""
    lines = ["### Builds and memory", "",
             "| mesh | triangles | library | build ms | peak MB |", "|---|---:|---|---:|---:|"]
    for mesh, m in results["meshes"].items():
        for name, row in m["libraries"].items():
            lines.append(f"| {mesh} | {m['triangles']} | {name} | {row['build_s'] * 1e3:.1f} | {_mb(row)} |")
    lines += ["", "### First hits (cast_rays and its peers)", "",
              "| mesh | ray set | library | Mrays/s | reference ÷ library | hit/miss ≠ | triangle ≠ | t off | settings |",
              "|---|---|---|---:|---:|---:|---:|---:|---|"]
    for mesh, m in results["meshes"].items():
        for kind, r in m["ray_sets"].items():
            reference = r["libraries"][r["reference"]]["mrays_per_s"]
            for name, row in r["libraries"].items():
                d = row.get("vs_reference")
                diffs = f"{d['hit_miss']} | {d['triangle']} | {d['t_off']}" if d else "ref | ref | ref"
                lines.append(f"| {mesh} | {kind} ({r['rays']}) | {name} | {row['mrays_per_s']:.2f} | "
                             f"{reference / row['mrays_per_s']:.2f} | {diffs} | {_settings(row['settings'])} |")
    lines += ["", "### Inside tests (contains and its peers)", "",
              "| mesh | points | library | Mpoints/s | errors | error rate |", "|---|---:|---|---:|---:|---:|"]
    for mesh, m in results["meshes"].items():
        c = m["contains"]
        for label, row in c.get("libraries", {}).items():
            lines.append(f"| {mesh} | {c['points']} | {label} | {row['mpoints_per_s']:.2f} | {row['errors']} | "
                         f"{row['error_rate'] * 100:.3f}% |")
    if "raycast" in results:
        lines += ["", *_raycast_extras(results["raycast"])]
    if any("raycast" in r["libraries"] for m in results["meshes"].values() for r in m["ray_sets"].values()):
        lines += ["", *_targets(results)]
    return "\n".join(lines)


def _raycast_extras(extras):
    peak = extras["memory"]
    lines = [f"### raycast alone ({extras['mesh']} mesh)", ""]
    for kind, o in extras["overhead"].items():
        medians = o["medians_s"]
        lines.append(
            f"- Python-side overhead, {o['rays']} {kind} rays: whole cast_rays {medians['whole call'] * 1e3:.1f} ms, "
            f"the extension call alone {medians['extension call'] * 1e3:.1f} ms; paired difference "
            f"{o['paired_gap_s'] * 1e3:.2f} ms = {o['python_layer_share'] * 100:.2f}% of the extension call. "
            f"The whole call on an empty scene: {medians['whole call, empty scene'] * 1e3:.1f} ms = "
            f"{o['empty_scene_share'] * 100:.1f}% of the mesh call (an upper bound on all but the traversal).")
    if "error" in peak:
        lines.append(f"- Peak memory of {peak.get('rays', 'the')} rays: failed ({peak['error']})")
    else:
        lines.append(f"- Peak memory of one call on {peak['rays']} float64 rays: inputs {peak['inputs_bytes'] / 2**20:.0f} MB "
                     f"+ added by the call {peak['added_bytes'] / 2**20:.0f} MB (outputs {peak['outputs_bytes'] / 2**20:.0f} MB): "
                     f"{peak['peak_over_inputs_plus_outputs']:.3f} x (inputs + outputs)")
    return lines


def _targets(results):
    """Issue 8's speed and correctness targets, met or missed, from the figures above."""
    lines = ["### Targets (issue 8, section 5)", "",
             "| mesh | ray set | raycast Mrays/s | fastest peer | ÷ fastest (≥ 1.0) | ÷ Open3D (≥ 3.0) |",
             "|---|---|---:|---|---:|---:|"]
    for mesh, m in results["meshes"].items():
        for kind, r in m["ray_sets"].items():
            rows = r["libraries"]
            if "raycast" not in rows:
                continue
            ours = rows["raycast"]["mrays_per_s"]
            peers = {name: row["mrays_per_s"] for name, row in rows.items() if name != "raycast"}
            if not peers:
                continue
            best = max(peers, key=peers.get)
            open3d = f"{ours / peers['Open3D']:.2f}" if "Open3D" in peers else "-"
            lines.append(f"| {mesh} | {kind} | {ours:.2f} | {best} {peers[best]:.2f} | {ours / peers[best]:.2f} | {open3d} |")
    for mesh, m in results["meshes"].items():
        row = m["contains"].get("libraries", {}).get("raycast")
        if row is not None:
            lines.append(f"\n- contains on {mesh}: {row['errors']} errors in {m['contains']['points']} points (target 0)")
    return lines
