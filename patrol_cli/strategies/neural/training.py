r"""Training the graph-neural patroller: MAPPO with TorchRL's losses, on generated maps.

One update (:func:`update`): every process plays ``episodes`` patrols of freshly drawn
maps and teams (:mod:`.training_maps`), in worlds drawn from ``worlds``, the
decisions of a cycle in one batch or, with ``decide: in_turn``, agent after agent
(:func:`.rollout.play`); the advantages are TorchRL's
generalized advantage estimate over each agent's steps, with each step's own
discount ``γ_k`` (:mod:`.rollout`); then ``epochs`` passes of TorchRL's clipped PPO
loss (``ClipPPOLoss``: the clipped surrogate of Schulman et al. 2017, the critic's
loss and an entropy bonus) over minibatches. The policy is shared by every agent and
decides on each agent's own view (decentralised execution); the critic reads the true
state (centralised training): MAPPO (Yu et al., NeurIPS 2022). ``init`` starts from a
policy file's weights; ``critic: false`` drops the critic (an ablation).

Processes: ``processes: P`` trains with P processes under ``torch.distributed``
(gloo, on one machine): each plays its own episodes (its own seeds), the gradients
are averaged across processes before every optimiser step (all-reduce), and every
process takes the same number of steps, so the P copies of the network stay equal.
Process 0 writes the files.

Files in the output directory: ``policy.pt`` (the last policy, weights only,
:mod:`.policy`), ``checkpoint.pt`` (network, optimiser, the update reached: ``resume``
continues from it, also under a spec that asks for more updates), ``curve.csv`` (one
row per update) and ``tensorboard/`` (the same figures, when the tensorboard package is
installed). Randomness: update ``u`` of
process ``p`` draws everything from ``numpy.random.default_rng([seed, p, u])``, so a
resumed training continues as an uninterrupted one would (tested).
"""

from __future__ import annotations

import csv
import math
import os
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch
from pydantic import ValidationError
from tensordict import TensorDict
from tensordict.nn import TensorDictModule
from torchrl.modules import MaskedCategorical, ProbabilisticActor, ValueOperator
from torchrl.objectives import ClipPPOLoss
from torchrl.objectives.value.functional import vec_generalized_advantage_estimate

from patrol_cli import atomic
from patrol_cli.errors import PatrolError
from patrol_cli.strategies.neural.batch import Decision, collate
from patrol_cli.strategies.neural.config import NeuralTraining
from patrol_cli.strategies.neural.model import (
    ACTOR_KEYS,
    CRITIC_KEYS,
    Actor,
    Critic,
    PatrolNet,
)
from patrol_cli.strategies.neural.policy import load_policy, save_policy
from patrol_cli.strategies.neural.rollout import Episode, Samples, play
from patrol_cli.strategies.neural.training_maps import draw_map, draw_team

CURVE_COLUMNS = (
    "update", "decisions", "samples", "seconds", "decisions_per_s", "idleness_over_s",
    "reward", "entropy", "loss_objective", "loss_critic", "episodes",
)  # fmt: skip


def _modules(net: PatrolNet, cfg: NeuralTraining) -> ClipPPOLoss:
    actor = ProbabilisticActor(
        TensorDictModule(Actor(net), in_keys=list(ACTOR_KEYS), out_keys=["logits"]),
        in_keys={"logits": "logits", "mask": "action_mask"},
        distribution_class=MaskedCategorical,
        return_log_prob=True,
    )
    critic = ValueOperator(Critic(net), in_keys=list(CRITIC_KEYS), out_keys=["state_value"])
    loss = ClipPPOLoss(
        actor, critic, clip_epsilon=cfg.clip, entropy_coeff=cfg.entropy,
        critic_coeff=cfg.critic_coeff if cfg.critic else 0.0, normalize_advantage=True,
        loss_critic_type="smooth_l1",
    )  # fmt: skip
    loss.set_keys(
        action="action", sample_log_prob="sample_log_prob", value="state_value",
        advantage="advantage", value_target="value_target",
    )  # fmt: skip
    return loss


def actor_fn(net: PatrolNet, rng: np.random.Generator, device: torch.device,
             critic: bool = True) -> Callable:  # fmt: skip
    """``act(decisions) -> (chosen, log_prob, value)``: sample from the policy with ``rng``.

    Without the ``critic`` every value is 0, so GAE's advantages are the rewards that
    follow, each step discounted by its own γ_k times λ: no baseline, and with λ < 1 a
    shorter horizon too.
    """

    def act(decisions: list[Decision]):
        batch = collate(decisions, net.arch.hops)
        with torch.no_grad():
            logits = net.logits(*(batch[k].to(device) for k in ACTOR_KEYS))
            value = net.value(*(batch[k].to(device) for k in CRITIC_KEYS)).cpu()
            logp = torch.log_softmax(logits, -1).double().cpu().numpy()
        p = np.exp(logp) * batch["action_mask"].numpy()
        c = np.cumsum(p, axis=1)
        u = rng.random(len(decisions)) * c[:, -1]
        legal = batch["action_mask"].numpy().sum(1)
        chosen = np.minimum((c <= u[:, None]).sum(1), legal - 1)
        value = value.numpy() if critic else np.zeros(len(decisions), np.float32)
        return chosen, logp[np.arange(len(decisions)), chosen], value

    return act


def advantages(s: Samples, lmbda: float) -> tuple[torch.Tensor, torch.Tensor]:
    """GAE over each agent's rows (``done`` ends one), with each row's own discount."""
    shape = (1, len(s), 1)

    def col(x, dtype=torch.float32):
        return torch.tensor(x, dtype=dtype).reshape(shape)

    done = col(s.done, torch.bool)
    adv, target = vec_generalized_advantage_estimate(
        col(s.gamma), lmbda, col(s.value), col(s.next_value), col(s.reward), done,
        torch.zeros_like(done),
    )  # fmt: skip
    return adv.reshape(-1), target.reshape(-1)


def episodes_for(cfg: NeuralTraining, rng: np.random.Generator) -> list[Episode]:
    worlds = cfg.world_specs()
    out = []
    for _ in range(cfg.episodes):
        graph = draw_map(cfg.maps, rng)
        agents = draw_team(cfg.maps, graph.n_nodes, rng)
        world = worlds[int(rng.integers(len(worlds)))]
        out.append(Episode(graph, agents, world, rng, cfg.intervals, cfg.horizon, cfg.tail))
    return out


class Trainer:
    """One process's share of a training run; see the module docstring."""

    def __init__(self, cfg: NeuralTraining, out: Path, rank: int = 0, world_size: int = 1,
                 device: str = "cpu") -> None:  # fmt: skip
        self.cfg, self.out, self.rank, self.world_size = cfg, Path(out), rank, world_size
        self.device = torch.device(device)
        torch.set_num_threads(cfg.threads)
        torch.manual_seed(cfg.seed)  # the same initial network in every process
        self.net = PatrolNet(cfg.architecture()).to(self.device)
        if cfg.init is not None:
            self._start_from(Path(cfg.init))
        self.loss = _modules(self.net, cfg)
        self.opt = torch.optim.Adam(self.net.parameters(), lr=cfg.lr)
        self.update_index = 0

    def _start_from(self, path: Path) -> None:
        """Take the weights of the policy file ``path`` (PatrolError if they do not fit)."""
        net, _ = load_policy(path)
        if net.arch != self.net.arch:
            raise PatrolError(
                f"{path}: architecture {net.arch.as_dict()}, the spec's is "
                f"{self.net.arch.as_dict()} (neural.init)"
            )
        self.net.load_state_dict(net.state_dict())

    # -- files ---------------------------------------------------------------------------

    @property
    def checkpoint_path(self) -> Path:
        """Where the checkpoint is written."""
        return self.out / "checkpoint.pt"

    def save_checkpoint(self) -> None:
        """Write network, optimiser and the update reached, atomically."""
        tmp = self.out / f".checkpoint.pt.tmp{os.getpid()}"
        torch.save({"update": self.update_index, "net": self.net.state_dict(),
                    "opt": self.opt.state_dict(), "config": self.cfg.model_dump(mode="json")},
                   tmp)  # fmt: skip
        os.replace(tmp, self.checkpoint_path)

    def load_checkpoint(self) -> None:
        """Continue from the checkpoint (PatrolError: damaged, or of another spec)."""
        try:
            state = torch.load(self.checkpoint_path, map_location=self.device, weights_only=True)
            # A spec that only asks for more updates continues the same training.
            try:
                saved = NeuralTraining(**state["config"]).model_dump(
                    mode="json", exclude={"updates"}
                )
            except ValidationError:
                saved = None
            if saved != self.cfg.model_dump(mode="json", exclude={"updates"}):
                raise PatrolError(
                    f"{self.checkpoint_path}: saved by another training spec; "
                    "train into a new directory, or give the spec it was saved with"
                )
            if int(state["update"]) > self.cfg.updates:
                raise PatrolError(
                    f"{self.checkpoint_path}: already at update {state['update']}, past the "
                    f"spec's {self.cfg.updates} updates"
                )
            self.net.load_state_dict(state["net"])
            self.opt.load_state_dict(state["opt"])
            self.update_index = int(state["update"])
        except (KeyError, RuntimeError, EOFError, TypeError) as e:
            raise PatrolError(f"{self.checkpoint_path}: damaged checkpoint ({e})") from None

    # -- one update ----------------------------------------------------------------------

    def update(self) -> dict[str, float]:
        """Play this update's episodes, learn from them; the curve's figures."""
        cfg, u = self.cfg, self.update_index
        rng = np.random.default_rng([cfg.seed, self.rank, u])
        t0 = time.perf_counter()
        episodes = episodes_for(cfg, rng)
        samples = Samples()
        self.net.eval()
        act = actor_fn(self.net, rng, self.device, cfg.critic)
        play(episodes, act, samples, cfg.decide == "in_turn")
        collect = time.perf_counter() - t0
        adv, target = advantages(samples, cfg.lmbda)
        n = len(samples)
        steps = self._steps(max(1, math.ceil(n / cfg.minibatch)))
        self.net.train()
        stats = {"entropy": 0.0, "loss_objective": 0.0, "loss_critic": 0.0}
        for _ in range(cfg.epochs):
            for rows in np.array_split(rng.permutation(n), steps):
                td = self._batch(samples, rows, adv, target)
                losses = self.loss(td)
                if "loss_critic" not in losses.keys():  # TorchRL leaves it out at weight 0
                    losses["loss_critic"] = torch.zeros((), device=self.device)
                total = losses["loss_objective"] + losses["loss_critic"] + losses["loss_entropy"]
                self.opt.zero_grad()
                total.backward()
                self._average_gradients()
                torch.nn.utils.clip_grad_norm_(self.net.parameters(), cfg.max_grad_norm)
                self.opt.step()
                self.net.forget()
                for key in stats:
                    stats[key] += float(losses[key].detach()) / (cfg.epochs * steps)
        self.update_index += 1
        # Each episode's mean idleness over S, from its all-zero start to its end.
        idleness = [
            float(ep.acc.node_integral.sum()) / (ep.graph.n_nodes * ep.t_end) / ep.s
            for ep in episodes
        ]
        return {
            "samples": n,
            "decisions": sum(int(ep.acc.decisions[0]) for ep in episodes),
            "seconds": time.perf_counter() - t0,
            "decisions_per_s": len(samples.action) / max(collect, 1e-9),
            "idleness_over_s": float(np.mean(idleness)),
            "reward": float(np.mean(samples.reward)) if n else 0.0,
            "episodes": len(episodes),
            **stats,
        }

    def _batch(self, s: Samples, rows: np.ndarray, adv, target) -> TensorDict:
        data: dict[str, Any] = collate([s.decisions[r] for r in rows], self.net.arch.hops)
        index = torch.from_numpy(rows)
        data["action"] = torch.tensor([s.action[r] for r in rows], dtype=torch.int64)
        data["sample_log_prob"] = torch.tensor([s.log_prob[r] for r in rows], dtype=torch.float32)
        data["advantage"] = adv[index].unsqueeze(-1)
        data["value_target"] = target[index].unsqueeze(-1)
        return TensorDict(data, batch_size=[len(rows)]).to(self.device)

    def _steps(self, mine: int) -> int:
        """Minibatches per epoch: the most any process needs (all take the same number)."""
        if self.world_size == 1:
            return mine
        t = torch.tensor([mine])
        torch.distributed.all_reduce(t, op=torch.distributed.ReduceOp.MAX)
        return int(t.item())

    def _average_gradients(self) -> None:
        if self.world_size == 1:
            return
        for p in self.net.parameters():
            if p.grad is not None:
                torch.distributed.all_reduce(p.grad)
                p.grad /= self.world_size

    def _mean(self, row: dict[str, float]) -> dict[str, float]:
        if self.world_size == 1:
            return row
        keys = sorted(row)
        t = torch.tensor([float(row[k]) for k in keys], dtype=torch.float64)
        torch.distributed.all_reduce(t)
        summed = ("samples", "decisions", "episodes", "decisions_per_s")
        return {k: float(v) if k in summed else float(v) / self.world_size
                for k, v in zip(keys, t.tolist(), strict=True)}  # fmt: skip

    # -- the run ---------------------------------------------------------------------------

    def run(self, resume: bool = False, progress: bool = True) -> None:
        """Train to ``updates``, writing the curve, checkpoints and the policy."""
        cfg = self.cfg
        lead = self.rank == 0
        if resume and self.checkpoint_path.is_file():
            self.load_checkpoint()
        if lead:
            self.out.mkdir(parents=True, exist_ok=True)
        curve = self.out / "curve.csv"
        if lead and (self.update_index == 0 or not curve.is_file()):
            with curve.open("w", newline="") as f:
                csv.writer(f).writerow(CURVE_COLUMNS)
        elif lead:  # resumed: the rows after the checkpoint are played again
            rows = curve.read_text().splitlines()
            kept = [rows[0]] + [r for r in rows[1:] if int(r.split(",")[0]) <= self.update_index]
            atomic.write_text(curve, "\n".join(kept) + "\n")
        writer = _tensorboard(self.out) if lead else None
        bar = None
        if lead and progress:
            from tqdm import tqdm

            bar = tqdm(total=cfg.updates, initial=self.update_index, desc="gnn", unit="update")
        total_decisions = 0.0
        while self.update_index < cfg.updates:
            row = self._mean(self.update())
            total_decisions += row["decisions"]
            if lead:
                line = {**row, "update": self.update_index}
                with curve.open("a", newline="") as f:
                    csv.writer(f).writerow([_fmt(line[c]) for c in CURVE_COLUMNS])
                if writer is not None:
                    for k, v in line.items():
                        if k != "update":
                            writer.add_scalar(k, v, self.update_index)
                    writer.flush()
                if bar is not None:
                    bar.update(1)
                    bar.set_postfix(idle=f"{row['idleness_over_s']:.3f}", H=f"{row['entropy']:.2f}")
                last = self.update_index == cfg.updates
                if last or self.update_index % cfg.checkpoint_every == 0:
                    self.save_checkpoint()
                    save_policy(self.out / "policy.pt", self.net, self._meta())
        if bar is not None:
            bar.close()
        if writer is not None:
            writer.close()

    def _meta(self) -> dict[str, Any]:
        return {"trained_updates": self.update_index, "config": self.cfg.model_dump(mode="json")}


def _fmt(v: float) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _tensorboard(out: Path) -> Any:
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:  # tensorboard is optional: the curve is in curve.csv too
        return None
    return SummaryWriter(str(out / "tensorboard"))


def _process(rank: int, cfg: NeuralTraining, out: str, port: int, device: str,
             resume: bool) -> None:  # fmt: skip
    os.environ.setdefault("MASTER_ADDR", "127.0.0.1")
    os.environ["MASTER_PORT"] = str(port)
    torch.distributed.init_process_group("gloo", rank=rank, world_size=cfg.processes)
    try:
        Trainer(cfg, Path(out), rank, cfg.processes, device).run(resume, progress=rank == 0)
    finally:
        torch.distributed.destroy_process_group()


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def train(cfg: NeuralTraining, out: Path, device: str = "cpu", resume: bool = False,
          progress: bool = True) -> Path:  # fmt: skip
    """Train into ``out``; returns the policy file's path."""
    out = Path(out)
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise PatrolError(f"--device {device}: no CUDA device here (torch {torch.__version__})")
    if cfg.processes == 1:
        Trainer(cfg, out, 0, 1, device).run(resume, progress)
    else:
        out.mkdir(parents=True, exist_ok=True)
        torch.multiprocessing.spawn(
            _process, args=(cfg, str(out), free_port(), device, resume), nprocs=cfg.processes
        )
    return out / "policy.pt"


__all__ = ["CURVE_COLUMNS", "NeuralTraining", "Trainer", "advantages", "train"]
