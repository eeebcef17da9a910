#!/usr/bin/env python3
"""Run an acquisition on the simulated gonioreflectometer with a progress bar, then fit it.

    python3 simulated_acquisition.py [SESSION_FOLDER] [PLAN]

Ctrl-C stops the session after the current sample; run the script again with the same folder
and it resumes where it stopped.
"""
import pathlib
import sys

import gonio


def progress_bar(done, total, width=40):
    filled = width * done // max(total, 1)
    print(f"\r[{'#' * filled}{'.' * (width - filled)}] {done}/{total}", end="", flush=True)


def main():
    session = pathlib.Path(sys.argv[1] if len(sys.argv) > 1 else "session")
    plan = sys.argv[2] if len(sys.argv) > 2 else "random:2000"
    resume = (session / "session.json").exists()
    try:
        summary = gonio.acquire("sim:material=glossy", plan, session, resume=resume,
                                progress=progress_bar)
    except KeyboardInterrupt:
        print(f"\nstopped; run again to resume {session}")
        sys.exit(130)
    print()
    print(f"{summary['measured']} samples in {summary['wall_seconds']:.2f} s "
          f"({summary['rig_seconds'] / 3600:.1f} h of rig time) -> {summary['output']}")
    result = gonio.fit(summary["output"])
    print("fit:", {name: value.round(4).tolist() for name, value in result.params.items()})
    print(f"cost {result.cost:.6g}, median relative error "
          f"{result.goodness['overall']['median_rel_error']:.3%}")


if __name__ == "__main__":
    main()
