import os

os.environ.setdefault("WANDB_MODE", "offline")

import torch  # noqa: E402

# The suite runs on 2 CPU cores shared with other jobs: one intra-op thread per test process avoids
# oversubscription (two threads fighting over busy cores are much slower than one). This is the one
# place that sets it, for every test file.
torch.set_num_threads(1)
