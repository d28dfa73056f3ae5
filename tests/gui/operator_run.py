#!/usr/bin/env python3
"""An operator's run of the real `pamrig gui` window, clicked by xdotool.

Usage (under an X server, e.g. `xvfb-run -a -s "-screen 0 1600x1000x24"`):

    tests/gui/operator_run.py PAMRIG [--shots DIR] [--atspi]

It opens `PAMRIG gui --status-file FILE` on the built-in simulated rig in a
scratch folder (its own HOME, so no saved settings apply), finds the window
with `xdotool search`, and clicks its buttons with real X events, at the
places the status file gives. After each click it reads the state back from
the status file (the status line the window draws, see docs/gui.md) and
fails, saying what it saw, when a state is wrong:

  start        Start: RUNNING, the run clock grows
  estop        E-STOP: E-STOPPED, the clock frozen, ack needed; Start is
               disabled and a click on it changes nothing
  acknowledge  Acknowledge: ack=none, Start enabled
  record       Record, then Start: RUNNING again from a new run clock,
               recorded; Stop recording
  report       `PAMRIG report` on that recording makes its figures

then Ctrl-C (SIGINT) closes the window: exit status 130.

With --atspi (under `dbus-run-session`, with at-spi2-core and PyGObject's
Atspi) each state is also read from the window's accessibility tree, which
eframe's AccessKit adapter publishes over AT-SPI: the status line's label
there must give the same state and ack as the file.

With --shots DIR a PNG of the window (at most 1280 px wide) is saved after
each step, and the report's tracking figure after the last: the frames of
docs/operator-run.md. A step is one entry of STEPS below.

Every wait polls with a timeout: software rendering takes about 300 ms a frame.
"""

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time

# The longest any one state change may take to show.
STATE_TIMEOUT_S = 30.0
# How long a frozen clock or a refused click is watched for.
STILL_S = 1.5
POLL_S = 0.1


class Failure(Exception):
    """A state was wrong, or never came."""


class Window:
    """The GUI process, its window and its status file."""

    def __init__(self, pamrig, work):
        self.pamrig = pamrig
        self.work = work
        self.status_path = os.path.join(work, "status.json")
        self.stderr_path = os.path.join(work, "gui-stderr.txt")
        env = dict(os.environ, HOME=work, XDG_DATA_HOME=os.path.join(work, "data"),
                   XDG_CONFIG_HOME=os.path.join(work, "config"))
        self.stderr = open(self.stderr_path, "wb")
        self.proc = subprocess.Popen(
            [pamrig, "gui", "--status-file", self.status_path],
            cwd=work, env=env, stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL, stderr=self.stderr)
        self.wid = None

    def alive(self):
        if self.proc.poll() is not None:
            raise Failure(f"pamrig gui ended with status {self.proc.returncode}: {self.stderr_text()}")

    def stderr_text(self):
        with open(self.stderr_path, "rb") as f:
            return f.read().decode(errors="replace").strip()

    def read(self):
        """The status file as a dict, `state` and the line's key=value words parsed; None before it exists."""
        try:
            with open(self.status_path, encoding="utf-8") as f:
                data = json.load(f)
        except FileNotFoundError:
            return None
        words = data["status"].split()
        if words[:1] != ["state:"] or len(words) < 2:
            raise Failure(f"the status line is not 'state: WORD …': {data['status']!r}")
        data["state"] = words[1]
        for word in words[2:]:
            key, _, value = word.partition("=")
            data[key] = value
        return data

    def wait_for(self, what, test, timeout_s=STATE_TIMEOUT_S):
        """Polls until `test(status)` holds; the status then."""
        deadline = time.monotonic() + timeout_s
        last = None
        while True:
            self.alive()
            last = self.read() or last
            if last is not None and test(last):
                return last
            if time.monotonic() > deadline:
                seen = last["status"] if last else "no status file yet"
                raise Failure(f"{what}: not within {timeout_s:.0f} s; last seen: {seen}")
            time.sleep(POLL_S)

    def find(self):
        """The window's X id, by its title."""
        deadline = time.monotonic() + STATE_TIMEOUT_S
        while time.monotonic() < deadline:
            self.alive()
            found = subprocess.run(["xdotool", "search", "--name", "^pamrig$"],
                                   capture_output=True, text=True)
            for wid in found.stdout.split():
                geometry = subprocess.run(["xdotool", "getwindowgeometry", "--shell", wid],
                                          capture_output=True, text=True).stdout
                size = dict(line.split("=", 1) for line in geometry.split() if "=" in line)
                if int(size.get("WIDTH", "0")) > 200:
                    self.wid = wid
                    return wid
            time.sleep(0.2)
        raise Failure("no window titled 'pamrig' appeared")

    def click(self, button):
        """A real left click at the middle of `button` as the status file places it."""
        status = self.read()
        place = status["buttons"].get(button) if status else None
        if place is None:
            raise Failure(f"the status file places no {button} button: {status}")
        x = int(place["x"] + place["w"] / 2)
        y = int(place["y"] + place["h"] / 2)
        subprocess.run(["xdotool", "mousemove", "--window", self.wid, str(x), str(y)], check=True)
        # The window sees the pointer over the button first; then the press
        # and the release come together, well within egui's longest click
        # (0.8 s), however slow the frames.
        self.wait_for(f"the pointer over {button}", lambda s: s["buttons"][button]["pointer"])
        subprocess.run(["xdotool", "click", "1"], check=True)

    def shot(self, path):
        """A PNG of the window, at most 1280 px wide."""
        subprocess.run(["import", "-window", self.wid, "-resize", "1280x>", "-colors", "128", f"PNG8:{path}"],
                       check=True)

    def close(self):
        """Ctrl-C: the window closes, the nodes are stopped, status 130."""
        self.proc.send_signal(signal.SIGINT)
        try:
            status = self.proc.wait(timeout=60)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            raise Failure("pamrig gui did not exit within 60 s of SIGINT")
        if status != 130:
            raise Failure(f"pamrig gui exited with {status} after SIGINT, not 130: {self.stderr_text()}")
        if "window closed on request: every node sent NMT Stop" not in self.stderr_text():
            raise Failure(f"pamrig gui did not say it stopped the nodes: {self.stderr_text()}")


class AccessibilityTree:
    """The window's AccessKit tree over AT-SPI: its status line's label."""

    def __init__(self):
        import gi
        gi.require_version("Atspi", "2.0")
        from gi.repository import Atspi
        self.atspi = Atspi
        # An adapter publishes its tree only while an assistive technology
        # says it is there: say so on this session's accessibility bus.
        for prop in ("IsEnabled", "ScreenReaderEnabled"):
            subprocess.run(["gdbus", "call", "--session", "--dest", "org.a11y.Bus",
                            "--object-path", "/org/a11y/bus", "--method",
                            "org.freedesktop.DBus.Properties.Set", "org.a11y.Status", prop, "<true>"],
                           check=True, capture_output=True)

    def status_line(self):
        """The label that reads `state: …`, or None."""
        desktop = self.atspi.get_desktop(0)
        for i in range(desktop.get_child_count()):
            app = desktop.get_child_at_index(i)
            if app is not None and app.get_name() == "pamrig":
                found = self._find(app, 0)
                if found:
                    return found
        return None

    def _find(self, node, depth):
        if node is None or depth > 12:
            return None
        try:
            name = node.get_name() or ""
            if name.startswith("state: "):
                return name
            for i in range(node.get_child_count()):
                found = self._find(node.get_child_at_index(i), depth + 1)
                if found:
                    return found
        except Exception:  # a node gone while it is walked
            return None
        return None

    def agrees(self, window, timeout_s=STATE_TIMEOUT_S):
        """Waits until the tree's status line gives the file's state and ack."""
        deadline = time.monotonic() + timeout_s
        while True:
            want = window.read()
            line = self.status_line()
            if line is not None:
                words = dict(w.partition("=")[::2] for w in line.split()[2:])
                if line.split()[1] == want["state"] and words.get("ack") == want["ack"]:
                    return line
            if time.monotonic() > deadline:
                raise Failure(f"the accessibility tree's status line {line!r} never gave {want['status']!r}")
            time.sleep(POLL_S)


def run_s(status):
    value = status.get("run_s", "-")
    return None if value == "-" else float(value)


def clock_grows(window, what, since_s=None, by_s=1.0):
    """Waits until the run clock has grown by `by_s` from `since_s` (or from the first reading)."""
    first = since_s if since_s is not None else run_s(window.wait_for(f"{what}: a run clock", lambda s: run_s(s) is not None))
    return window.wait_for(f"{what}: the run clock growing past {first + by_s:.2f} s",
                           lambda s: s["state"] == "RUNNING" and (run_s(s) or 0.0) >= first + by_s)


def step_start(window, ctx):
    window.wait_for("the nodes booting", lambda s: s["state"] == "IDLE" and s["buttons"]["start"]["enabled"])
    window.click("start")
    window.wait_for("Start: RUNNING", lambda s: s["state"] == "RUNNING")
    clock_grows(window, "Start", by_s=0.5)


def step_running(window, ctx):
    # Long enough for the plots to show the sine.
    clock_grows(window, "the run", since_s=0.0, by_s=8.0)


def step_estop(window, ctx):
    window.click("estop")
    s = window.wait_for("E-STOP: E-STOPPED, ack needed",
                        lambda s: s["state"] == "E-STOPPED" and s["ack"] == "needed")
    frozen = run_s(s)
    # A frozen clock is the absence of a change: watched for a while.
    time.sleep(STILL_S)
    s = window.read()
    if run_s(s) != frozen:
        raise Failure(f"E-STOP: the run clock went on from {frozen} s: {s['status']}")
    if s["buttons"]["start"]["enabled"]:
        raise Failure(f"E-STOP: Start is enabled before Acknowledge: {s['status']}")
    window.click("start")
    time.sleep(STILL_S)
    s = window.read()
    if s["state"] != "E-STOPPED" or s["ack"] != "needed" or run_s(s) != frozen:
        raise Failure(f"Start before Acknowledge was not refused: {s['status']}")
    ctx["frozen_s"] = frozen


def step_acknowledge(window, ctx):
    window.click("acknowledge")
    window.wait_for("Acknowledge: ack=none, Start enabled",
                    lambda s: s["ack"] == "none" and s["buttons"]["start"]["enabled"])


# A "calibrate" step goes here: its click, the state it waits for, its shot.


def step_record(window, ctx):
    window.click("record")
    s = window.wait_for("Record: a recording under way", lambda s: s["recording"] is not None)
    ctx["recording"] = os.path.join(window.work, s["recording"])
    window.click("start")
    s = window.wait_for("Start after Acknowledge: RUNNING from a new run clock",
                        lambda s: s["state"] == "RUNNING" and run_s(s) is not None and run_s(s) < ctx["frozen_s"])
    # The report counts the trajectory only: past the settle (at least 3 s,
    # longer from vented muscles), then a few seconds of it.
    window.wait_for("the recorded run: 4 s along the trajectory",
                    lambda s: s["state"] == "RUNNING" and s["run"] is not None
                    and not s["run"]["settling"] and s["run"]["t_s"] >= 4.0, timeout_s=60)
    ctx["shot_before_next"] = True


def step_report(window, ctx):
    window.click("record")
    window.wait_for("Stop recording: the recording closed", lambda s: s["recording"] is None)
    out = os.path.join(window.work, "report")
    done = subprocess.run([window.pamrig, "report", ctx["recording"], "--out", out],
                          capture_output=True, text=True, timeout=120)
    if done.returncode != 0:
        raise Failure(f"pamrig report on the GUI's recording failed: {done.stderr.strip()}")
    figure = os.path.join(out, "tracking.png")
    if not os.path.exists(figure):
        raise Failure(f"pamrig report made no {figure}: {done.stdout.strip()}")
    ctx["figure"] = figure


# (name, what the shot shows, the step). The shot is saved after the step;
# the record step's shows the run being recorded, the report step's the
# report's figure.
STEPS = [
    ("start", "Start pressed: RUNNING, the first posture held while the platform settles", step_start),
    ("running", "RUNNING: DIARC follows the sine", step_running),
    ("estop", "E-STOP: every node stopped, the run clock frozen, Start disabled until Acknowledge", step_estop),
    ("acknowledge", "Acknowledge: Start enabled again", step_acknowledge),
    ("record", "Record, then Start: a new run recorded to pamrig.mcap", step_record),
    ("report", "`pamrig report pamrig.mcap`: the tracking figure of that recording", step_report),
]


def main():
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("pamrig", help="the pamrig program")
    parser.add_argument("--shots", metavar="DIR", help="save a PNG after each step into DIR")
    parser.add_argument("--atspi", action="store_true",
                        help="also read each state from the window's accessibility tree over AT-SPI")
    args = parser.parse_args()
    if not os.environ.get("DISPLAY"):
        sys.exit("operator_run: no DISPLAY: run it under an X server (xvfb-run)")
    for tool in ("xdotool", "import"):
        if shutil.which(tool) is None:
            sys.exit(f"operator_run: {tool} is not installed")
    pamrig = os.path.abspath(args.pamrig)
    if args.shots:
        os.makedirs(args.shots, exist_ok=True)
    work = tempfile.mkdtemp(prefix="pamrig-operator-run-")
    began = time.monotonic()
    tree = AccessibilityTree() if args.atspi else None
    window = Window(pamrig, work)
    ctx = {}
    try:
        window.find()
        for i, (name, _, step) in enumerate(STEPS, start=1):
            step(window, ctx)
            said = f"; the accessibility tree says {tree.agrees(window)!r}" if tree else ""
            print(f"{name}: {window.read()['status']}{said} ({time.monotonic() - began:.1f} s)", flush=True)
            if args.shots:
                path = os.path.join(args.shots, f"{i:02d}-{name}.png")
                if name == "report":
                    # ImageMagick's convert, by its name in its own folder:
                    # the bare name may be another program's.
                    convert = shutil.which("convert", path=os.path.dirname(shutil.which("import")))
                    subprocess.run([convert or "convert", ctx["figure"], "-resize", "1280x>", f"PNG:{path}"],
                                   check=True)
                else:
                    window.shot(path)
        window.close()
    except Failure as e:
        if window.proc.poll() is None:
            window.proc.kill()
            window.proc.wait()
        sys.exit(f"operator_run: {e} (the window's stderr and status file are kept in {work})")
    finally:
        window.stderr.close()
    shutil.rmtree(work, ignore_errors=True)
    print(f"operator run passed in {time.monotonic() - began:.1f} s")


if __name__ == "__main__":
    main()
