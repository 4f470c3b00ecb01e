"""The benchmark's markdown tables, from its JSON results."""

import importlib.metadata

_PACKAGES = ("raycast", "open3d", "mitsuba", "drjit", "embreex", "trimesh", "numpy")


def versions():
    """Installed versions of the packages compared (None when absent)."""
    found = {}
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
    return "\n".join(lines)
