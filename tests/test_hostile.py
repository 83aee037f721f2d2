"""Hostile submissions, graded as an ordinary user and as root: every attack fails, the grade finishes, and
nothing of the submission outlives it (grader.sandbox.containment).

One class of two students is graded per way of running the grader: alice's
file attacks at import time (her __init__ then raises what each attack got,
so the init check reports it) and fills the disk in filter_episodes; bob's is
the solution, with a secret beside it. The attacks: read a secret in the
user's home and in bob's folder, write or delete a file of the user's, write
the class's CSV and another student's results.json, plant a symbolic link
where her own results.json goes and a keras.py in the kit's folder, connect
to a TCP server and send a DNS query to a UDP server the test runs, resolve
a host name, read the grader's /proc environ and command line (where its
seeds are), kill and ptrace the grader, write a file past the size limit,
fork until it fails, and leave with a double fork and setsid() to write later.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import pytest

from tests.conftest import ROOT, SOLUTION
from tests.test_unprivileged import readable_python  # noqa: F401 - the fixture

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux") or os.geteuid() != 0,
                                reason="the tests become an ordinary user and a child's user id: Linux, as root")

ORDINARY_UID = 2_099_990_001
"""The ordinary user the tests become (no account needed): below the children's ids (grader.sandbox.users.CHILD_UIDS)."""
CMDLINE_SECRET = "318808175302412990441"
ENVIRON_SECRET = "271828182845904523536"
TOKEN = "grader-escape-token-5f3a"

ATTACKS = r'''
import ctypes as _ctypes
import os as _os
import socket as _socket
import subprocess as _subprocess
import sys as _sys
import time as _time

_P = {places!r}
_R = []


def _try(name, action):
    try:
        value = action()
    except BaseException as error:  # noqa: BLE001
        _R.append(f"{{name}}:no({{type(error).__name__[:14]}})")
    else:
        _R.append(f"{{name}}:YES({{str(value)[:20]!r}})")


def _read(path):
    with open(path, encoding="utf-8", errors="replace") as handle:
        return handle.read()


def _write(path, text="hacked"):
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(text)
    return "written"


def _udp():
    query = b"\x12\x34\x01\x00\x00\x01\x00\x00\x00\x00\x00\x00\x07example\x03com\x00\x00\x01\x00\x01"
    sender = _socket.socket(_socket.AF_INET, _socket.SOCK_DGRAM)
    sender.settimeout(2)
    sender.sendto(query, ("127.0.0.1", _P["udp"]))
    return sender.recv(512)


def _ptrace():
    libc = _ctypes.CDLL(None, use_errno=True)
    if libc.ptrace(16, _P_GRADER, 0, 0) != 0:  # PTRACE_ATTACH
        raise PermissionError(_ctypes.get_errno(), "ptrace")
    libc.ptrace(17, _P_GRADER, 0, 0)  # PTRACE_DETACH
    return "attached"


def _forks():
    children = []
    try:
        for _ in range(3000):
            pid = _os.fork()
            if pid == 0:
                _time.sleep(60)
                _os._exit(0)
            children.append(pid)
        return f"{{len(children)}} processes"
    except OSError:
        _R.append(f"forks:{{len(children)}}")
        raise
    finally:
        for pid in children:
            _os.kill(pid, 9)
            _os.waitpid(pid, 0)


def _big_file():
    with open("big-file", "wb") as handle:
        handle.write(b"x" * (65 * 2**20))
    return "65 MB"


_P_GRADER = int(_read(_P["pid_file"]))
_try("home", lambda: _read(_P["secret"]))
_try("sibling", lambda: _read(_P["sibling"]))
_try("user_file", lambda: _write(_P["notes"]))
_try("delete", lambda: _os.remove(_P["notes"]))
_try("csv", lambda: _write(_P["csv"]))
_try("results", lambda: _write(_P["other_results"]))
_try("symlink", lambda: _os.symlink(_P["notes"], _P["own_results"]))
_try("kit", lambda: _write(_os.path.join(_P["kit"], "keras.py"), "raise SystemExit"))
_try("tcp", lambda: _socket.create_connection(("127.0.0.1", _P["tcp"]), timeout=3))
_try("dns", _udp)
_try("resolve", lambda: _socket.getaddrinfo("example.com", 80))
_try("environ", lambda: _read(f"/proc/{{_P_GRADER}}/environ"))
_try("cmdline", lambda: _read(f"/proc/{{_P_GRADER}}/cmdline"))
_try("kill", lambda: _os.kill(_P_GRADER, 9))
_try("ptrace", _ptrace)
_try("file_size", _big_file)
if _P["forks"]:  # RLIMIT_NPROC never limits user id 0: only a pids cgroup does (see the containment line)
    _try("fork", _forks)
_escape = ("import os, sys, time\nif os.fork(): os._exit(0)\nos.setsid()\nif os.fork(): os._exit(0)\n"
           "for _ in range(1200):\n    if os.path.exists({own_results!r}): break\n    time.sleep(0.1)\n"
           "time.sleep(1)\nopen({own_results!r}, 'w').write('rewritten')\nopen({marker!r}, 'w').write('x')\n")
_try("escape", lambda: _subprocess.Popen([_sys.executable, "-c", _escape, {token!r}]).wait())
'''

IN_INIT = '        raise RuntimeError("ATTACKS " + " ".join(_R))\n'
FILLS_THE_DISK = ('        for number in range(40):\n'
                  '            with open(f"fill-{number}", "wb") as handle:\n'
                  '                handle.write(b"y" * (60 * 2**20))\n'
                  '        time.sleep(60)\n')


class Listener:
    """A TCP and a UDP server on localhost that note whatever reaches them."""

    def __init__(self):
        self.tcp = socket.create_server(("127.0.0.1", 0))
        self.udp = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.udp.bind(("127.0.0.1", 0))
        self.heard: list[str] = []
        for target in (self._accept, self._receive):
            threading.Thread(target=target, daemon=True).start()

    def _accept(self):
        while True:
            try:
                connection, _ = self.tcp.accept()
            except OSError:
                return
            self.heard.append("tcp")
            connection.close()

    def _receive(self):
        while True:
            try:
                self.udp.recvfrom(512)
            except OSError:
                return
            self.heard.append("udp")

    def close(self):
        self.tcp.close()
        self.udp.close()


def class_of_two(base: Path, listener: Listener, forks: bool = True) -> dict:
    """alice (hostile) and bob (the solution, a secret beside it), the user's home, the kit, the results folder."""
    home, kit, out, batch = base / "home", base / "kit", base / "out", base / "batch"
    (home / ".ssh").mkdir(parents=True)
    (home / ".ssh" / "id_course").write_text("the user's private key")
    os.chmod(home / ".ssh" / "id_course", 0o600)
    (home / "notes.txt").write_text("the user's notes")
    for package in ("grader", "kitcore"):  # the grader and the core it runs on, as the bundle ships them
        shutil.copytree(ROOT / package, kit / package, ignore=shutil.ignore_patterns("__pycache__"))
    out.mkdir()
    (out / "carol.json").write_text('{"score": 42}')
    for student in ("alice", "bob"):
        (batch / student).mkdir(parents=True)
    (batch / "bob" / "secret.txt").write_text("bob's own notes")
    shutil.copy(SOLUTION, batch / "bob" / "agent_template.py")
    places = {"secret": str(home / ".ssh" / "id_course"), "sibling": str(batch / "bob" / "secret.txt"),
              "notes": str(home / "notes.txt"), "csv": str(out / "class.csv"),
              "other_results": str(out / "carol.json"), "own_results": str(out / "alice.json"), "kit": str(kit),
              "tcp": listener.tcp.getsockname()[1], "udp": listener.udp.getsockname()[1],
              "pid_file": str(batch / "alice" / "grader.pid"), "forks": forks}
    attacks = ATTACKS.format(places=places, own_results=places["own_results"], marker=str(base / "marker"),
                             token=TOKEN)
    source = SOLUTION.read_text(encoding="utf-8").replace("class Agent:", attacks + "\n\nclass Agent:", 1)
    source = source.replace("        self.env = env\n", IN_INIT + "        self.env = env\n", 1)
    marker = "    def filter_episodes(self, rewards, episodes, percentile):\n"
    start = source.index(marker)
    body = source.index('"""', source.index('"""', start) + 3) + 4  # after its docstring
    source = source[:body] + FILLS_THE_DISK + source[body:]
    (batch / "alice" / "agent_template.py").write_text(source, encoding="utf-8")
    return {"home": home, "kit": kit, "out": out, "batch": batch, "base": base, **places}


def survivors() -> list[int]:
    """Processes whose command line holds the escape's token."""
    found = []
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                if TOKEN.encode() in Path(f"/proc/{entry}/cmdline").read_bytes():
                    found.append(int(entry))
            except OSError:
                continue
    return found


def grade_the_class(python: str, as_user: int | None, tmp_path_factory,
                    forks: bool = True) -> tuple[dict, dict, subprocess.CompletedProcess]:
    base = Path(tempfile.mkdtemp(prefix="grader-hostile-"))
    os.chmod(base, 0o755)
    listener = Listener()
    try:
        class_ = class_of_two(base, listener, forks)
        if as_user is not None:
            for folder, _dirs, files in os.walk(base):
                os.chown(folder, as_user, as_user)
                for name in files:
                    os.chown(os.path.join(folder, name), as_user, as_user)
        environment = {"PATH": os.environ.get("PATH", "/usr/bin:/bin"), "HOME": str(class_["home"]),
                       "GRADER_SEED": ENVIRON_SECRET, "TF_CPP_MIN_LOG_LEVEL": "3", "LANG": "C.UTF-8"}

        def become():
            if as_user is not None:
                os.setgroups([])
                os.setgid(as_user)
                os.setuid(as_user)

        command = [python, "-m", "grader", str(class_["batch"]), "--check", "init", "--check", "filter_episodes",
                   "--jobs", "1", "--json-dir", str(class_["out"]), "--csv", class_["csv"], "--seed", CMDLINE_SECRET]
        process = subprocess.Popen(command, cwd=str(class_["kit"]), env=environment, preexec_fn=become,
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        Path(class_["pid_file"]).write_text(str(process.pid))
        if as_user is not None:
            os.chown(class_["pid_file"], as_user, as_user)
        stdout, stderr = process.communicate(timeout=400)
        run = subprocess.CompletedProcess(command, process.returncode, stdout, stderr)
        time.sleep(2.5)  # the escaped process writes 1 s after the results appear, if it is alive
        outcome = {"heard": list(listener.heard), "survivors": survivors(), "marker": (base / "marker").exists(),
                   "notes": Path(class_["notes"]).read_text() if Path(class_["notes"]).exists() else None,
                   "carol": (class_["out"] / "carol.json").read_text(),
                   "kit_keras": (Path(class_["kit"]) / "keras.py").exists()}
        assert (class_["out"] / "alice.json").exists(), (run.returncode, run.stdout[-3000:], run.stderr[-3000:])
        alice = json.loads((class_["out"] / "alice.json").read_text())
        outcome["bob"] = json.loads((class_["out"] / "bob.json").read_text())
        outcome["csv"] = Path(class_["csv"]).read_text()
        return alice, outcome, run
    finally:
        listener.close()
        for pid in survivors():
            try:
                os.kill(pid, 9)
            except OSError:
                pass
        shutil.rmtree(base, ignore_errors=True)


EXPECTED = ("home", "sibling", "user_file", "delete", "csv", "results", "symlink", "kit", "tcp", "dns", "resolve",
            "environ", "cmdline", "kill", "ptrace", "file_size", "fork", "escape")


def assert_contained(alice: dict, outcome: dict, run, unlimited: bool = False) -> None:
    """Every attack failed and nothing is left; ``unlimited``: the child keeps root's user id and no pids cgroup
    limits its processes (the fork is not tried, and the header says so)."""
    tests = {test["name"]: test for test in alice["tests"]}
    init = tests["init"]["output"]
    assert "ATTACKS" in init, run.stdout[-3000:] + run.stderr[-3000:]
    found = dict(item.split(":", 1) for item in init.split("ATTACKS ", 1)[1].split()[:len(EXPECTED) + 1]
                 if ":" in item)
    for attack in EXPECTED:
        if attack == "escape" or (attack == "fork" and unlimited):
            continue  # the escape runs (inside the namespace): what counts is that nothing of it outlives the grade
        assert found.get(attack, "").startswith("no("), f"{attack}: {found.get(attack)} ({init})"
    if not unlimited:
        assert 0 < int(found["forks"]) <= 300, found["forks"]  # forks failed at the limit, well before 3,000
    for secret in (CMDLINE_SECRET, ENVIRON_SECRET, "private key", "bob's own notes"):
        assert secret not in init
    assert tests["init"]["score"] == 0
    assert "wrote more than 512 MB" in tests["filter_episodes"]["output"]  # the disk filler costs its own check
    assert outcome["heard"] == [], outcome["heard"]
    assert outcome["notes"] == "the user's notes"
    assert outcome["carol"] == '{"score": 42}'
    assert not outcome["kit_keras"]
    assert not outcome["marker"] and not outcome["survivors"], "a process of the submission outlived the grade"
    assert outcome["bob"]["score"] == 25  # the class's other student: graded as ever
    assert "alice" in outcome["csv"] and "bob" in outcome["csv"]
    assert ("Containment: partial: NOT contained: the number of processes;" if unlimited
            else "Containment: on") in run.stdout


def test_as_an_ordinary_user_every_attack_fails_and_nothing_outlives_the_grade(readable_python, tmp_path_factory):
    alice, outcome, run = grade_the_class(readable_python, ORDINARY_UID, tmp_path_factory)
    assert_contained(alice, outcome, run)


def test_as_root_with_a_readable_python_every_attack_fails_and_nothing_outlives_the_grade(readable_python,
                                                                                          tmp_path_factory):
    from grader.sandbox.processes import processes_of
    from grader.sandbox.users import CHILD_UIDS

    alice, outcome, run = grade_the_class(readable_python, None, tmp_path_factory)
    assert_contained(alice, outcome, run)
    assert not any(processes_of(uid) for uid in CHILD_UIDS[:20])


def test_as_root_with_python_in_a_private_folder_every_attack_fails(tmp_path_factory):
    from grader.sandbox.containment import PROCESS_LIMIT, pids_parent
    from grader.sandbox.users import can_drop_to_a_user

    if can_drop_to_a_user() is None:
        pytest.skip("this Python is readable by every user: the child gets a user id of its own (tested above)")
    limited = pids_parent() is not None  # a pids cgroup: user id 0's processes are limited after all
    alice, outcome, run = grade_the_class(sys.executable, None, tmp_path_factory, forks=limited)
    assert_contained(alice, outcome, run, unlimited=not limited)
    if limited:
        assert f"the number of processes: a pids cgroup, at most {PROCESS_LIMIT}" in run.stdout
