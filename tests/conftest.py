import os

os.environ.setdefault("WANDB_MODE", "offline")

import pytest  # noqa: E402
import torch  # noqa: E402

# The suite runs on 2 CPU cores shared with other jobs: one intra-op thread per test process avoids
# oversubscription (two threads fighting over busy cores are much slower than one). This is the one
# place that sets it, for every test file.
torch.set_num_threads(1)


@pytest.fixture(scope="session")
def ray_head(tmp_path_factory):
    """A Ray head on 127.0.0.1 with two CPUs (two actors), shared by the Ray tests of evaluation and
    training and stopped after the last test. Ray
    (the [ray] extra, which scripts/setup.sh installs) authenticates with a token since 2.61: one
    for this head, in the environment of the head and of this process (the driver)."""
    import secrets
    import socket
    import subprocess
    import sys
    from pathlib import Path

    import ray  # noqa: F401  (the extra must be installed: an ImportError is a failure, not a skip)

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    token, previous = secrets.token_hex(16), os.environ.get("RAY_AUTH_TOKEN")
    os.environ["RAY_AUTH_TOKEN"] = token
    ray_cli = str(Path(sys.executable).with_name("ray"))
    temp = tmp_path_factory.mktemp("ray")
    start = [ray_cli, "start", "--head", "--node-ip-address=127.0.0.1", f"--port={port}", "--num-cpus=2"]
    start += ["--include-dashboard=false", "--disable-usage-stats", f"--temp-dir={temp}"]
    try:
        subprocess.run(start, check=True, capture_output=True, timeout=180)
        yield f"127.0.0.1:{port}"
    finally:
        subprocess.run([ray_cli, "stop", "--force"], capture_output=True, timeout=120)
        if previous is None:
            os.environ.pop("RAY_AUTH_TOKEN", None)
        else:
            os.environ["RAY_AUTH_TOKEN"] = previous
