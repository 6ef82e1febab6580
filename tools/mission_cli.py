"""``uuv-mission``: upload, download, clear and list a vehicle's mission over MAVLink.

    uuv-mission upload missions/paper-helix.waypoints
    uuv-mission download saved.plan
    uuv-mission list
    uuv-mission clear

Any pymavlink URL (``--url``, default ``udpin:127.0.0.1:14550``: where the autopilot sends
to a ground station). Files: QGC WPL 110 (``.waypoints``, ``.txt``) or QGroundControl
``.plan`` JSON, by extension. The client side of the mission microservice: it answers the
vehicle's MISSION_REQUEST_INT, resends on timeout, and reports the vehicle's MISSION_ACK and
STATUSTEXT. Exit codes: 0 done, 1 refused by the vehicle or no answer, 2 bad input.
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

os.environ.setdefault("MAVLINK20", "1")

from pymavlink import mavutil  # noqa: E402
from tqdm import tqdm  # noqa: E402

from autopilot.cli_common import ArgumentParser, fail, stdout_may_close  # noqa: E402
from autopilot.core import mission as mi  # noqa: E402
from autopilot.core.mission import MissionItem  # noqa: E402
from autopilot.links.mission_file import (  # noqa: E402
    MissionFileError,
    load_mission_file,
    save_mission_file,
)

PROG = "uuv-mission"
ml = mavutil.mavlink
RESULTS = {v: k[len("MAV_MISSION_"):] for k, v in vars(ml).items()
           if k.startswith("MAV_MISSION_") and not k.startswith("MAV_MISSION_TYPE")
           and isinstance(v, int) and k != "MAV_MISSION_RESULT_ENUM_END"}


class TransferError(RuntimeError):
    pass


class MissionClient:
    def __init__(self, url: str, target: int = 1, timeout: float = 1.5, retries: int = 5,
                 say: Callable[[str], None] = print) -> None:
        self.c = mavutil.mavlink_connection(url, source_system=255, source_component=190)
        self.url = url
        self.target = target
        self.timeout = timeout
        self.retries = retries
        self.say = say
        self.texts: list[str] = []
        self._beat = 0.0

    def close(self) -> None:
        self.c.close()

    def _recv(self, types: set[str], timeout: float) -> Any:
        end = time.monotonic() + timeout
        while True:
            now = time.monotonic()
            if now >= end:
                return None
            if now - self._beat > 1.0:
                self.c.mav.heartbeat_send(ml.MAV_TYPE_GCS, ml.MAV_AUTOPILOT_INVALID, 0, 0, 0)
                self._beat = now
            msg = self.c.recv_match(blocking=True, timeout=min(0.1, end - now))
            if msg is None or msg.get_srcSystem() != self.target:
                continue
            kind = msg.get_type()
            if kind == "STATUSTEXT":
                self.texts.append(msg.text)
                self.say(f"vehicle: {msg.text}")
            if kind in types:
                return msg

    def connect(self, timeout: float = 10.0) -> None:
        if self._recv({"HEARTBEAT"}, timeout) is None:
            raise TransferError(f"no heartbeat from system {self.target} on {self.url} "
                                f"within {timeout:g} s")

    def upload(self, items: list[MissionItem], bar: tqdm | None = None) -> None:
        mav, t = self.c.mav, self.target
        mav.mission_count_send(t, 1, len(items), ml.MAV_MISSION_TYPE_MISSION)
        last_sent = -1
        misses = 0
        while True:
            msg = self._recv({"MISSION_REQUEST_INT", "MISSION_REQUEST", "MISSION_ACK"},
                             self.timeout)
            if msg is None:
                misses += 1
                if misses > self.retries:
                    raise TransferError(f"upload: no answer from the vehicle after item "
                                        f"{last_sent} ({self.retries + 1} tries)")
                if last_sent < 0:
                    mav.mission_count_send(t, 1, len(items), ml.MAV_MISSION_TYPE_MISSION)
                else:
                    self._send_item(items[last_sent])
                continue
            misses = 0
            if msg.mission_type != ml.MAV_MISSION_TYPE_MISSION:
                continue
            if msg.get_type() == "MISSION_ACK":
                if msg.type == ml.MAV_MISSION_ACCEPTED:
                    return
                raise TransferError(f"upload refused by the vehicle: "
                                    f"{RESULTS.get(msg.type, msg.type)}")
            if not 0 <= msg.seq < len(items):
                raise TransferError(f"vehicle asked for item {msg.seq} of {len(items)}")
            self._send_item(items[msg.seq])
            if bar is not None and msg.seq > last_sent:
                bar.update(msg.seq - last_sent)
            last_sent = max(last_sent, msg.seq)

    def _send_item(self, it: MissionItem) -> None:
        self.c.mav.mission_item_int_send(self.target, 1, it.seq, it.frame, it.command,
                                         it.current, it.autocontinue, it.param1, it.param2,
                                         it.param3, it.param4, it.x, it.y, it.z,
                                         ml.MAV_MISSION_TYPE_MISSION)

    def _ask(self, send: Callable[[], None], types: set[str], cond: Callable[[Any], bool],
             what: str) -> Any:
        for _ in range(self.retries + 1):
            send()
            end = time.monotonic() + self.timeout
            while time.monotonic() < end:
                msg = self._recv(types, end - time.monotonic())
                if msg is not None and cond(msg):
                    return msg
        raise TransferError(f"no {what} from the vehicle after {self.retries + 1} requests")

    def download(self, bar_factory: Callable[[int], tqdm] | None = None) -> list[MissionItem]:
        mav, t = self.c.mav, self.target
        count = self._ask(lambda: mav.mission_request_list_send(t, 1,
                                                                ml.MAV_MISSION_TYPE_MISSION),
                          {"MISSION_COUNT"},
                          lambda m: m.mission_type == ml.MAV_MISSION_TYPE_MISSION,
                          "MISSION_COUNT").count
        bar = bar_factory(count) if bar_factory is not None else None
        items = []
        for seq in range(count):
            def request(s: int = seq) -> None:
                mav.mission_request_int_send(t, 1, s, ml.MAV_MISSION_TYPE_MISSION)

            def answers(m: Any, s: int = seq) -> bool:
                return bool(m.get_type() == "MISSION_ACK" or m.seq == s)

            m = self._ask(request, {"MISSION_ITEM_INT", "MISSION_ACK"}, answers, f"item {seq}")
            if m.get_type() == "MISSION_ACK":
                raise TransferError(f"download refused by the vehicle at item {seq}: "
                                    f"{RESULTS.get(m.type, m.type)}")
            items.append(MissionItem(m.seq, m.frame, m.command, m.current, m.autocontinue,
                                     m.param1, m.param2, m.param3, m.param4, m.x, m.y, m.z))
            if bar is not None:
                bar.update(1)
        mav.mission_ack_send(t, 1, ml.MAV_MISSION_ACCEPTED, ml.MAV_MISSION_TYPE_MISSION)
        if bar is not None:
            bar.close()
        return items

    def clear(self) -> None:
        mav, t = self.c.mav, self.target
        ack = self._ask(lambda: mav.mission_clear_all_send(t, 1, ml.MAV_MISSION_TYPE_MISSION),
                        {"MISSION_ACK"}, lambda m: True, "MISSION_ACK")
        if ack.type != ml.MAV_MISSION_ACCEPTED:
            raise TransferError(f"clear refused: {RESULTS.get(ack.type, ack.type)}")


def describe(it: MissionItem) -> str:
    def f(v: float) -> str:
        return "-" if math.isnan(v) else f"{v:g}"

    if it.frame in mi.GLOBAL_FRAMES:
        where = f"lat {it.x * 1e-7:.7f} lon {it.y * 1e-7:.7f} alt {f(it.z)} m"
    elif it.frame == mi.FRAME_LOCAL_NED:
        where = f"x {it.x / mi.LOCAL_SCALE:g} y {it.y / mi.LOCAL_SCALE:g} z {f(it.z)} m"
    else:
        where = ""
    frame = mi.FRAME_NAMES.get(it.frame, str(it.frame))
    return (f"{it.seq:4d}  {it.name:<21} {frame:<24} p1 {f(it.param1)} p2 {f(it.param2)} "
            f"p3 {f(it.param3)} p4 {f(it.param4)}  {where}")


@stdout_may_close
def main(argv: Sequence[str] | None = None) -> int:
    ap = ArgumentParser(prog=PROG, description="Upload, download, clear or list the mission "
                        "of a MAVLink vehicle (QGC WPL 110 or .plan files).")
    ap.add_argument("--url", default="udpin:127.0.0.1:14550",
                    help="pymavlink connection URL (default: udpin:127.0.0.1:14550)")
    ap.add_argument("--target-system", type=int, default=1, metavar="N")
    ap.add_argument("--timeout", type=float, default=1.5, help="s per request (default 1.5)")
    ap.add_argument("--quiet", action="store_true", help="no progress bar")
    sub = ap.add_subparsers(dest="action", required=True)
    up = sub.add_parser("upload", help="send a mission file to the vehicle")
    up.add_argument("file")
    down = sub.add_parser("download", help="save the vehicle's mission to a file")
    down.add_argument("file")
    sub.add_parser("list", help="print the vehicle's mission")
    sub.add_parser("clear", help="delete the vehicle's mission")
    args = ap.parse_args(argv)
    items: list[MissionItem] = []
    if args.action == "upload":
        try:
            items = load_mission_file(args.file)
        except MissionFileError as exc:
            fail(PROG, str(exc))
    client = MissionClient(args.url, args.target_system, args.timeout,
                           say=lambda s: tqdm.write(s, file=sys.stderr))
    bar_opts: dict[str, Any] = {"disable": args.quiet, "unit": "item", "leave": False}
    try:
        client.connect()
        if args.action == "upload":
            with tqdm(total=len(items), desc="upload", **bar_opts) as bar:
                client.upload(items, bar)
            print(f"uploaded {len(items)} items from {args.file}")
        elif args.action in ("download", "list"):
            items = client.download(lambda n: tqdm(total=n, desc="download", **bar_opts))
            if args.action == "download":
                save_mission_file(args.file, items)
                print(f"downloaded {len(items)} items to {args.file}")
            else:
                print(f"{len(items)} items")
                for it in items:
                    print(describe(it))
        else:
            client.clear()
            print("mission cleared")
    except TransferError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 1
    finally:
        client.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
