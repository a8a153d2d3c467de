"""What the off-track alarm sees from cameras at another frame rate than the one its score was designed on
(10 fps): the test split's ROC AUC and false-alarm rate with every normal, calibration and test demo as if
filmed at F times the rate, the experts as they are.

    python benchmarks/alarm_frame_rate.py CKPT --data DIR --rates 1 3

A demo "at F times its rate" has F - 1 frames between each two of its frames, their embeddings linearly
interpolated (a faster camera of the same motion); its scores are read back at the recorded frames, so the
off-track ground truth and the AUC are those of the recorded demo. Two alarms per rate:

- ``seconds``: each demo's rate is given (``normal_fps``, ``calibrate(fps=)``, ``scores(fps=)``), so every
  history spans the same 2.4 s (foldlab since stop 30);
- ``frames``: the rate is not given, so the history is the same number of frames back (0, 3, ..., 24), which
  at 3x the rate spans 0.8 s (foldlab before).

The alarm is calibrated for the evaluation's 5% (``--rate``).
"""

from __future__ import annotations

import argparse

from frame_rate_probe import faster  # benchmarks/: the same faster camera as the progress probe

from foldlab.alarm import OffTrackAlarm, alarm_roc
from foldlab.session import open_session


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("ckpt")
    p.add_argument("--data", required=True)
    p.add_argument("--rates", nargs="+", type=int, default=[1, 3])
    p.add_argument("--rate", type=float, default=0.05, help="the false-alarm rate calibrated for")
    args = p.parse_args(argv)
    session = open_session(args.ckpt, data=args.data, progress_bar=False)
    index, experts = session.index, {d.id for d in session.experts}
    val = index.split("val")
    bank = [d for d in index.split("train") if d.id not in experts]
    test = index.split("test")
    emb = {d.id: session.embed_demo(d) for d in [*bank, *val, *test]}
    fps = session.experts[0].fps
    print(f"{len(bank)} bank, {len(val)} val, {len(test)} test demos; experts at {fps:g} fps")
    print("| rate | history | lags (frames) | ROC AUC | false alarms | detected |")
    print("|---|---|---|---|---|---|")
    for f in args.rates:
        at = {k: faster(e, f) for k, e in emb.items()}
        for kind in ("seconds", "frames"):
            rate = fps * f if kind == "seconds" else None  # None: the alarm's own rate, fps
            alarm = OffTrackAlarm(session.estimator, normal=[at[d.id] for d in bank], fps=fps,
                                  normal_fps=None if rate is None else [rate] * len(bank))
            alarm.calibrate([at[d.id] for d in val], args.rate,
                            fps=None if rate is None else [rate] * len(val))
            scored = [(d, alarm.scores(at[d.id], rate)[::f]) for d in test]
            r = alarm_roc(alarm, scored)
            lags = alarm.lags(rate)
            print(f"| {f}x | {kind} | {lags[1]}, {lags[2]}, ..., {lags[-1]} | {r['roc_auc']:.3f} | "
                  f"{r['false_alarm_rate']:.1%} | {r['detection_rate']:.1%} |")
            if f == 1:
                break  # at the recorded rate both are the same alarm
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
