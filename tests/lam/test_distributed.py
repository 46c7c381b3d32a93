"""Two gloo ranks under DistributedDataParallel keep VQ codebooks and weights identical."""

import os
import socket

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from fakes import moving_square_pairs, tiny_config, to_tensor
from latent_gym.lam import build


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def _worker(rank: int, port: int, queue) -> None:
    os.environ.update(MASTER_ADDR="127.0.0.1", MASTER_PORT=str(port))
    torch.set_num_threads(1)
    dist.init_process_group("gloo", rank=rank, world_size=2)
    try:
        torch.manual_seed(0)  # same initial weights on both ranks
        model = build(tiny_config(regularizer="vq", regularizer_options={"dead_code_threshold": 0.995}))
        wrapped = torch.nn.parallel.DistributedDataParallel(model)
        optimizer = torch.optim.AdamW(wrapped.parameters(), lr=1e-2)
        obs, next_obs, _ = moving_square_pairs(8, seed=rank)  # different data per rank
        restarts = 0.0
        for _ in range(4):
            loss, stats = wrapped(to_tensor(obs), to_tensor(next_obs))
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            restarts += float(stats["vq/restarts"])  # stats are tensors; a float travels by value
        # numpy copies travel by value (shared tensor storage dies with the worker)
        queue.put((rank, {k: v.numpy().copy() for k, v in model.state_dict().items()}, restarts))
        # Both ranks done before either tears gloo down: a rank that exits first can abort the
        # other's gloo threads at exit ("terminate called without an active exception", seen in CI).
        dist.barrier()
    finally:
        dist.destroy_process_group()


@pytest.mark.skipif(not dist.is_available(), reason="torch.distributed unavailable")
def test_ddp_replicas_stay_identical():
    context = mp.get_context("spawn")
    queue = context.Queue()
    port = _free_port()
    processes = [context.Process(target=_worker, args=(rank, port, queue)) for rank in range(2)]
    for process in processes:
        process.start()
    results = dict((rank, (state, restarts)) for rank, state, restarts in (queue.get(timeout=120) for _ in range(2)))
    for process in processes:
        process.join(timeout=60)
        assert process.exitcode == 0
    (state0, restarts0), (state1, _) = results[0], results[1]
    assert restarts0 > 0  # the high threshold forces restarts, which must agree across ranks
    for key in state0:
        assert (state0[key] == state1[key]).all(), key
