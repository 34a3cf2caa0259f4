#!/usr/bin/env python3
"""The panel bound to a network address asks for its token (docs/panel.md, "Turning it on"): papilio
runs in a network namespace of the test's own, its panel on a veth link's address; headless
Chromium, outside the namespace as another machine would be, opens the page without the token
and is refused (the page says so and gets no samples; the WebSocket's handshake is answered 401),
then with it and is served. The namespace and its link are made and removed here.
    token_netns_test.py SOURCE_DIR PAPILIO"""
import os
import re
import signal
import socket
import subprocess
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from panel_browser import Run, browser, sim_config, wait_for  # noqa: E402

HOST, PEER = "10.79.0.2", "10.79.0.1"  # the board's address in the namespace; this side's


def sh(cmd):
    subprocess.run(cmd, shell=True, check=True)


def handshake_status(host, port, query=""):
    s = socket.create_connection((host, port), timeout=5)
    s.sendall(("GET /rpc%s HTTP/1.1\r\nHost: %s:%d\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
               "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n" %
               (query, host, port)).encode())
    head = s.recv(200).decode(errors="replace")
    s.close()
    return int(head.split()[1]) if head.startswith("HTTP/1.1") else 0


def main(src, papilio):
    if os.geteuid() != 0:
        print("panel token test: SKIPPED: needs root for a network namespace (ip netns) and its veth link")
        return 77
    ns, a, b = "papilio-panel-%d" % os.getpid(), "ppa%d" % os.getpid(), "ppb%d" % os.getpid()
    tmp = tempfile.mkdtemp(prefix="papilio-panel-")
    token = "k7Qw-2xV_9mZ.pR4tY8uLs3N"
    token_file = os.path.join(tmp, "panel.token")
    fd = os.open(token_file, os.O_WRONLY | os.O_CREAT, 0o600)
    os.write(fd, (token + "\n").encode())
    os.close(fd)
    cfg = os.path.join(tmp, "panel.toml")
    with open(cfg, "w") as f:
        f.write(sim_config(src, '[panel]\nlisten = "%s:8080"\ntoken_file = "%s"\n' % (HOST, token_file)))
    # A group- or world-readable token is refused at load, with its fix.
    os.chmod(token_file, 0o644)
    check = subprocess.run([papilio, "check", "--config", cfg], capture_output=True, text=True)
    assert check.returncode == 2 and "chmod 600" in check.stderr, check.stderr
    os.chmod(token_file, 0o600)

    driver = browser()
    run = None
    try:
        sh("ip netns add %s" % ns)
        sh("ip link add %s type veth peer name %s" % (a, b))
        sh("ip link set %s netns %s" % (b, ns))
        sh("ip addr add %s/24 dev %s && ip link set %s up" % (PEER, a, a))
        sh("ip netns exec %s sh -c 'ip link set lo up && ip addr add %s/24 dev %s && ip link set %s up'" %
           (ns, HOST, b, b))
        run = Run(["ip", "netns", "exec", ns, papilio, "run", "--config", cfg, "-q"])
        assert run.url == "http://%s:8080/" % HOST, run.url
        # Without the token: the handshake is answered 401, and the page says it was refused.
        assert handshake_status(HOST, 8080) == 401
        assert handshake_status(HOST, 8080, "?token=" + token[:-1] + "x") == 401
        driver.get(run.url)
        wait_for(driver, "document.getElementById('conn').classList.contains('bad') && "
                         "document.getElementById('conn').textContent.includes('token')",
                 what="the page to say it was refused")
        time.sleep(1)
        assert driver.execute_script("return window.papilio.samples") == 0, "samples reached a page without the token"
        assert driver.execute_script("return window.papilio.state") == "offline"
        # With it: served.
        assert handshake_status(HOST, 8080, "?token=" + token) == 101
        driver.get(run.url + "?token=" + token)
        wait_for(driver, "window.papilio.samples > 5", timeout=20, what="samples with the token")
    finally:
        driver.quit()
        if run:
            run.proc.send_signal(signal.SIGINT)
            code, log = run.wait()
            run.kill()
        subprocess.run("ip link del %s" % a, shell=True, stderr=subprocess.DEVNULL)
        subprocess.run("ip netns del %s" % ns, shell=True, stderr=subprocess.DEVNULL)
    assert code == 0, log
    # Two handshakes and the page's tries (it tries again, backing off) refused; the page with the
    # token served.
    m = re.search(r"panel +(\d+) connections, (\d+) refused", log)
    assert m and int(m.group(2)) >= 3 and int(m.group(1)) > int(m.group(2)), log
    print("panel token test: refused without the token (401 and on the page), served with it")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main(sys.argv[1], sys.argv[2]))
    except AssertionError as e:
        print("panel token test: FAILED: %s" % e, file=sys.stderr)
        sys.exit(1)
