"""raycast-batch: many scenes x many views, on this machine or on a Ray cluster.

    raycast-batch MANIFEST [--ray ADDRESS|auto] [--workers N] [--chunk N] [--summary FILE]

Each job of the manifest (see raycast._manifest) writes output/NNNN/ per view, the files
``raycast render`` writes for that camera (the same library function writes them), and
output/cameras.json. Views whose files are all there are skipped, so a run that was
stopped resumes where it stopped. The summary JSON goes to stdout (and to --summary):
views, rendered, skipped, seconds, views_per_second, failures (one line each).
Exit status: 0 done, 1 some job failed, 2 bad manifest or arguments, 130 interrupted.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from typing import List, Optional

from tqdm import tqdm

from raycast._batch_local import run_local
from raycast._batch_work import job_summary, pending_views, sweep_temporaries
from raycast._manifest import ManifestError, load_manifest


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="raycast-batch", description=__doc__.split("\n\n")[0])
    parser.add_argument("manifest", help="the manifest JSON file")
    parser.add_argument("--ray", metavar="ADDRESS|auto",
                        help="run on the Ray cluster at ADDRESS (auto: the one ray start made here)")
    parser.add_argument("--workers", type=int, metavar="N",
                        help="views at a time: threads locally (default: every core), tasks in flight / 2 on Ray "
                             "(default: the cluster's CPUs)")
    parser.add_argument("--chunk", type=int, metavar="N",
                        help="views per Ray task (default: a job's views / (4 x CPUs), 1 to 64)")
    parser.add_argument("--retries", type=int, default=3, metavar="N",
                        help="Ray retries of a task whose worker died (default: 3)")
    parser.add_argument("--summary", metavar="FILE", help="also write the summary JSON to FILE")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    return parser


def _positive(parser: argparse.ArgumentParser, name: str, value: Optional[int], zero_ok: bool = False) -> None:
    if value is not None and (value < 0 or (value == 0 and not zero_ok)):
        parser.error(f"{name}: must be a {'non-negative' if zero_ok else 'positive'} whole number, got {value}")


def main(argv: Optional[List[str]] = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    _positive(parser, "--workers", args.workers)
    _positive(parser, "--chunk", args.chunk)
    _positive(parser, "--retries", args.retries, zero_ok=True)
    try:
        jobs = load_manifest(args.manifest)
    except ManifestError as error:
        print(f"raycast-batch: {error}", file=sys.stderr)
        return 2

    start = time.perf_counter()
    summaries = {job.index: job_summary(job) for job in jobs}
    todo = {}
    for job in jobs:
        sweep_temporaries(job)  # left by a killed run; nothing else writes here now
        todo[job.index] = pending_views(job)
        summaries[job.index]["skipped"] = job.view_count - len(todo[job.index])
    total = sum(len(views) for views in todo.values())

    interrupted = False
    facts = {}
    bar = tqdm(total=total, unit="view", desc="raycast-batch", disable=True if args.quiet else None,
               file=sys.stderr, dynamic_ncols=True)
    try:
        if args.ray:
            from raycast._batch_ray import run_ray
            facts = run_ray(jobs, todo, summaries, args.ray, args.workers or 0, args.chunk or 0, args.retries,
                            bar.update)
        else:
            run_local(jobs, todo, summaries, args.workers or os.cpu_count() or 1, bar.update)
    except KeyboardInterrupt:
        interrupted = True
    except RuntimeError as error:
        bar.close()
        print(f"raycast-batch: {error}", file=sys.stderr)
        return 2
    finally:
        bar.close()
    if not interrupted:
        for job in jobs:
            sweep_temporaries(job)

    seconds = time.perf_counter() - start
    rendered = sum(s["rendered"] for s in summaries.values())
    failures = [{"job": s["job"], "scene": s["scene"], "message": s["error"]}
                for s in summaries.values() if s["error"] is not None]
    summary = {
        "views": sum(job.view_count for job in jobs),
        "rendered": rendered,
        "skipped": sum(s["skipped"] for s in summaries.values()),
        "seconds": round(seconds, 6),
        "views_per_second": rendered / seconds if seconds > 0 else 0.0,
        "failures": failures,
        "interrupted": interrupted,
        "runner": "ray" if args.ray else "local",
        "jobs": list(summaries.values()),
        **facts,
    }
    text = json.dumps(summary, indent=2)
    print(text)
    if args.summary:
        with open(args.summary, "w", encoding="utf-8") as out:
            out.write(text + "\n")
    for failure in failures:
        print(f"raycast-batch: jobs[{failure['job']}]: {failure['message']}", file=sys.stderr)
    if interrupted:
        return 130
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
