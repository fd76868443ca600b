"""FastPoseCNN training: two stages (mask branch, then everything), RAdam, ReduceLROnPlateau,
gradient clipping, autocast on CUDA, DDP under torchrun, validation with metrics.evaluate,
CSV/PNG logging, checkpoints every N steps and the best one, exact resume.

Outputs in cfg["output_dir"]: config.yaml (resolved), run.json (seed, versions), log.csv,
curves.png, checkpoints/{last,best}.pt (fastposecnn.checkpoint format, loadable by fpc-infer)
and checkpoints/last_state.pt (model, optimiser, scheduler, RNG, step: what --resume reads).
"""

import contextlib
import copy
import json
import math
import os
import sys
import time
from datetime import datetime, timezone

import numpy as np
import torch
import torch.distributed as dist
import yaml
from tqdm import tqdm

import nocs
from nocs.atomic import atomic_write_bytes
from nocs.errors import DataError
from fastposecnn import losses
from fastposecnn.data import augment
from fastposecnn.data.collate import batch_to, collate
from fastposecnn.data.dataset import NocsViews
from fastposecnn.model import DEFAULT_CONFIG as MODEL_DEFAULTS, FastPoseCNN
from fastposecnn.postprocess import break_masks
from fastposecnn.train_log import TrainLog
from fastposecnn.train_state import ResumableSampler, load_state, rng_state, save_state, set_rng_state

DEFAULTS = {
    "seed": 0,
    "output_dir": "out/train",
    "device": "auto",             # auto | cpu | cuda
    "amp": "bf16",                # autocast dtype on CUDA: bf16 | fp16 | none (CPU: always fp32)
    "deterministic": True,        # deterministic algorithms on CPU
    "threads": None,              # torch CPU threads (None: torch's default, one per core)
    "data": {
        "train": None,            # NOCS-layout folder (required)
        "val": None,              # held-out folder validated in-process (optional)
        "size": [320, 240],       # [W, H] the views are resized to; null = as stored
        "intrinsics": "camera",   # of the stored images: camera | real | fx,fy,cx,cy
        "augment": dict(augment.DEFAULTS),  # photometric parameters; null = no augmentation
        "workers": 2,
        "skip_bad": False,
        "max_train_views": None,  # use the first n views only (quick runs)
        "max_val_views": None,
    },
    "model": dict(MODEL_DEFAULTS),
    "backbone_weights": None,     # torchvision ResNet state dict (.pth), optional
    "optim": {"batch_size": 2, "lr": 1.0e-4, "weight_decay": 3.0e-4, "grad_clip_norm": 10.0,
              "plateau_factor": 0.25, "plateau_patience": 3, "min_lr": 1.0e-7},
    "schedule": {
        "stage1_epochs": 50.0,    # mask branch only (pose heads frozen, no voting)
        "stage2_epochs": 50.0,    # the whole model
        "stage1_steps": None,     # explicit step counts override the epochs
        "stage2_steps": None,
        "log_every_steps": 20,
        "val_every_steps": 1000,  # also at each stage's end
        "ckpt_every_steps": 500,
        "stop_at_step": None,     # stop (checkpointed, resumable with --resume) after this step
    },
    "loss": {"weights": dict(losses.DEFAULT_WEIGHTS), "focal_alpha": 0.5, "focal_gamma": 2.0,
             "quaternion_eps": 0.1, "match_min_iou": 0.0, "unmatched_use_gt": True,
             "min_instance_area": 10},
    "val": {"min_instance_area": 20, "num_hypotheses": 256, "best_metric": "mean"},
}

MASK_MODULES = ("encoder.", "decoders.mask.", "heads.mask.")


class ConfigError(ValueError):
    """A training config that cannot run here (missing folder setting, unavailable device)."""
HEADLINE = ("3D25", "3D50", "5°5cm", "10°5cm", "10°10cm")


# ----------------------------------------------------------------------------- set-up helpers

def distributed_context():
    """(rank, world, local_rank) from torchrun's environment; initialises the process group."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1, 0
    if not dist.is_initialized():
        dist.init_process_group("nccl" if torch.cuda.is_available() else "gloo")
    return dist.get_rank(), world, int(os.environ.get("LOCAL_RANK", "0"))


def select_device(name, local_rank):
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    if name == "cuda":
        if not torch.cuda.is_available():
            raise ConfigError("device: cuda requested but torch sees no CUDA device (use device=cpu)")
        torch.cuda.set_device(local_rank)
        return torch.device("cuda", local_rank)
    return torch.device("cpu")


def stage_steps(cfg, n_train, world):
    """-> (stage1_steps, stage2_steps) from explicit steps or epochs x batches per epoch."""
    per_epoch = ResumableSampler.batches_per_epoch(n_train, cfg["optim"]["batch_size"], world)
    sch = cfg["schedule"]
    s1 = sch["stage1_steps"] if sch["stage1_steps"] is not None else round(sch["stage1_epochs"] * per_epoch)
    s2 = sch["stage2_steps"] if sch["stage2_steps"] is not None else round(sch["stage2_epochs"] * per_epoch)
    return int(s1), int(s2), per_epoch


def set_stage(model, stage):
    """Stage "mask": only the encoder and the mask decoder/head train; "all": everything."""
    for name, p in model.named_parameters():
        p.requires_grad_(stage == "all" or name.startswith(MASK_MODULES))


def train_mode(model, stage):
    """model.train(), with the frozen branches of stage "mask" in eval mode (their batch-norm
    statistics and dropout stay untouched)."""
    model.train()
    if stage == "mask":
        for name, module in model.named_modules():
            if name and not (name + ".").startswith(MASK_MODULES) and not MASK_MODULES[0].startswith(name + "."):
                if name.startswith(("decoders.", "heads.")):
                    module.eval()


class MaskBranch(torch.nn.Module):
    """Stage one's forward: the encoder and the mask decoder/head only (the frozen pose
    decoders are not run) -> {"mask": (B, C, H, W) logits}, as FastPoseCNN.decode makes them."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, images):
        m = self.model
        h, w = images.shape[-2:]
        feats = m.encoder(m.pad(images))
        low = m.heads["mask"](m.decoders["mask"](feats))
        size = (feats[0].shape[-2] * 4, feats[0].shape[-1] * 4)
        up = torch.nn.functional.interpolate(low, size=size, mode="bilinear", align_corners=False)
        return {"mask": up[:, :, :h, :w]}


def make_optimizer(model, cfg):
    opt = cfg["optim"]
    params = [p for p in model.parameters() if p.requires_grad]
    optimizer = torch.optim.RAdam(params, lr=opt["lr"], weight_decay=opt["weight_decay"])
    scheduler = torch.optim.lr_scheduler.ReduceLROnPlateau(
        optimizer, mode="min", factor=opt["plateau_factor"], patience=opt["plateau_patience"],
        min_lr=opt["min_lr"])
    return optimizer, scheduler


def autocast(device, amp):
    if device.type != "cuda" or amp == "none":
        return contextlib.nullcontext()
    return torch.autocast("cuda", dtype=torch.bfloat16 if amp == "bf16" else torch.float16)


def predicted_instances(mask_logits, min_area):
    """(B, C, H, W) logits -> (B, H, W) int64 labels (0 = none) of the predicted instances:
    4-connected same-class components of the argmax map with >= min_area pixels."""
    return break_masks(mask_logits.detach().argmax(1), min_area).labels


def write_run_files(cfg, out_dir, resumed_step=None):
    """Save the resolved config and run.json (seed, versions, command line) beside the outputs."""
    os.makedirs(out_dir, exist_ok=True)
    atomic_write_bytes(os.path.join(out_dir, "config.yaml"),
                       yaml.safe_dump(cfg, sort_keys=False, allow_unicode=True).encode())
    run = {"seed": cfg["seed"], "version": nocs.__version__, "torch": torch.__version__,
           "python": sys.version.split()[0], "argv": sys.argv,
           "world_size": int(os.environ.get("WORLD_SIZE", "1")),
           "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds")}
    if resumed_step is not None:
        run["resumed_at_step"] = resumed_step
    path = os.path.join(out_dir, "run.json" if resumed_step is None else f"run_resume_{resumed_step}.json")
    atomic_write_bytes(path, json.dumps(run, indent=2).encode())


def save_model_checkpoint(path, model, cfg, step):
    """A checkpoint fpc-infer loads (fastposecnn.checkpoint format) with the training step."""
    from fastposecnn.checkpoint import save_checkpoint

    save_checkpoint(path, model, extra={"step": step, "train_config": cfg})


# ----------------------------------------------------------------------------- the run

class Trainer:
    """State of one training run (see `train`)."""

    def __init__(self, cfg, resume=False):
        self.cfg = copy.deepcopy(cfg)
        self.rank, self.world, local = distributed_context()
        self.device = select_device(cfg["device"], local)
        self.out_dir = cfg["output_dir"]
        self.ckpt_dir = os.path.join(self.out_dir, "checkpoints")
        self.main = self.rank == 0
        if cfg["threads"]:
            torch.set_num_threads(int(cfg["threads"]))
        if self.device.type == "cpu" and cfg["deterministic"]:
            torch.use_deterministic_algorithms(True, warn_only=True)
        torch.manual_seed(cfg["seed"])
        np.random.seed(cfg["seed"] % 2**32)
        data = cfg["data"]
        if not data["train"]:
            raise ConfigError("data.train: a NOCS-layout training folder is required")
        size = tuple(data["size"]) if data["size"] else None
        self.train_set = NocsViews(data["train"], size, data["intrinsics"], data["augment"],
                                   cfg["seed"], data["skip_bad"])
        if data["max_train_views"]:
            self.train_set.prefixes = self.train_set.prefixes[: int(data["max_train_views"])]
        self.val_set = None
        if data["val"]:
            self.val_set = NocsViews(data["val"], size, data["intrinsics"], None, cfg["seed"],
                                     data["skip_bad"])
            if data["max_val_views"]:
                self.val_set.prefixes = self.val_set.prefixes[: int(data["max_val_views"])]
        self.skipped = {p: why for p, why in self.train_set.skipped + (self.val_set.skipped if self.val_set else [])}
        self.model = FastPoseCNN(cfg["model"])
        if cfg["backbone_weights"]:
            from fastposecnn.model import load_torchvision_file
            load_torchvision_file(self.model.encoder, cfg["backbone_weights"])
        self.model.to(self.device)
        self.s1, self.s2, self.per_epoch = stage_steps(cfg, len(self.train_set), self.world)
        self.total = self.s1 + self.s2
        self.step, self.epoch, self.batch_in_epoch = 0, 0, 0
        self.best = -math.inf
        self.stage = None
        self._enter_stage("mask" if self.s1 > 0 else "all")
        self.scaler = torch.amp.GradScaler("cuda", enabled=self.device.type == "cuda" and cfg["amp"] == "fp16")
        if resume:
            self._resume()
        else:
            self.log = TrainLog(self.out_dir)
        if self.main:
            write_run_files(self.cfg, self.out_dir, self.step if resume else None)

    # -- stages, state

    def _enter_stage(self, stage):
        self.stage = stage
        set_stage(self.model, stage)
        self.optimizer, self.scheduler = make_optimizer(self.model, self.cfg)
        net = MaskBranch(self.model) if stage == "mask" else self.model
        if self.world > 1:
            dev = [self.device.index] if self.device.type == "cuda" else None
            net = torch.nn.parallel.DistributedDataParallel(net, device_ids=dev)
        self.net = net

    def state_dict(self):
        return {"step": self.step, "epoch": self.epoch, "batch_in_epoch": self.batch_in_epoch,
                "stage": self.stage, "best": self.best, "model": self.model.state_dict(),
                "optimizer": self.optimizer.state_dict(), "scheduler": self.scheduler.state_dict(),
                "scaler": self.scaler.state_dict(), "rng": rng_state(), "config": self.cfg,
                "skipped": self.skipped}

    def _resume(self):
        state = load_state(os.path.join(self.ckpt_dir, "last_state.pt"))
        self.model.load_state_dict(state["model"])
        if state["stage"] != self.stage:
            self._enter_stage(state["stage"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.scheduler.load_state_dict(state["scheduler"])
        self.scaler.load_state_dict(state["scaler"])
        self.step, self.epoch, self.batch_in_epoch = state["step"], state["epoch"], state["batch_in_epoch"]
        self.best = state["best"]
        self.skipped.update(state.get("skipped", {}))
        set_rng_state(state["rng"])
        self.log = TrainLog.load(self.out_dir, max_step=self.step)

    def save(self, best=False):
        if not self.main:
            return
        os.makedirs(self.ckpt_dir, exist_ok=True)
        save_state(os.path.join(self.ckpt_dir, "last_state.pt"), self.state_dict())
        save_model_checkpoint(os.path.join(self.ckpt_dir, "last.pt"), self.model, self.cfg, self.step)
        if best:
            save_model_checkpoint(os.path.join(self.ckpt_dir, "best.pt"), self.model, self.cfg, self.step)

    # -- one step

    def loss(self, outputs, batch, stage):
        lc = self.cfg["loss"]
        pred_labels = None
        if stage == "all":
            pred_labels = predicted_instances(outputs["mask"], lc["min_instance_area"])
        return losses.total_loss(outputs, batch, stage, lc["weights"], pred_labels, lc["focal_alpha"],
                                 lc["focal_gamma"], lc["match_min_iou"], lc["unmatched_use_gt"],
                                 lc["quaternion_eps"])

    def train_step(self, batch):
        train_mode(self.model, self.stage)
        with autocast(self.device, self.cfg["amp"]):
            outputs = self.net(batch["image"])
        loss, terms = self.loss(outputs, batch, self.stage)
        self.optimizer.zero_grad(set_to_none=True)
        self.scaler.scale(loss).backward()
        self.scaler.unscale_(self.optimizer)
        params = [p for p in self.model.parameters() if p.requires_grad]
        terms["grad_norm"] = float(torch.nn.utils.clip_grad_norm_(params, self.cfg["optim"]["grad_clip_norm"]))
        self.scaler.step(self.optimizer)
        self.scaler.update()
        return terms

    def check_bad(self, batch):
        for path, problem in batch["bad"]:
            if not self.cfg["data"]["skip_bad"]:
                raise DataError(path, problem + " (use --skip-bad to leave such views out)")
            self.skipped[path] = problem

    # -- loop

    def loader(self):
        self.train_set.set_epoch(self.epoch)
        sampler = ResumableSampler(len(self.train_set), self.cfg["seed"], self.epoch,
                                   self.cfg["optim"]["batch_size"], self.batch_in_epoch,
                                   self.rank, self.world)
        workers = int(self.cfg["data"]["workers"])
        return torch.utils.data.DataLoader(
            self.train_set, batch_size=self.cfg["optim"]["batch_size"], sampler=sampler,
            num_workers=workers, collate_fn=collate, pin_memory=self.device.type == "cuda",
            generator=torch.Generator().manual_seed(self.cfg["seed"]),
            persistent_workers=False, prefetch_factor=4 if workers else None)

    def validate(self):
        """Validation losses and headline metrics on the held-out set (rank 0), RNG untouched."""
        from fastposecnn.validate import validate

        with torch.random.fork_rng(devices=[self.device] if self.device.type == "cuda" else []):
            return validate(self.model, self.val_set, self.device, self.cfg, self.stage,
                            lambda o, b, s: self.loss(o, b, s), self.check_bad)

    def after_validation(self, row):
        metric = row.get("loss", row.get("train_loss"))
        if metric is not None and math.isfinite(metric):
            self.scheduler.step(metric)
        best = False
        if self.stage == "all" and self.val_set is not None:
            key = self.cfg["val"]["best_metric"]
            score = float(np.mean([row[k] for k in HEADLINE])) if key == "mean" else row[key]
            if score > self.best:
                self.best, best = score, True
        return best

    def run(self):
        bar = tqdm(total=self.total, initial=self.step, disable=not self.main, desc="fpc-train",
                   dynamic_ncols=True)
        try:
            self._loop(bar)
        finally:
            bar.close()
        if self.main:
            self.log.write()
        return self.summary()

    def _loop(self, bar):
        sch = self.cfg["schedule"]
        acc, n_acc, images, t0 = {}, 0, 0, time.perf_counter()
        while self.step < self.total:
            steps_before, batches_before = self.step, self.batch_in_epoch
            for batch in self.loader():
                self.batch_in_epoch += 1
                self.check_bad(batch)
                if batch["image"] is None:
                    continue
                if self.step == self.s1 and self.stage == "mask":
                    self._enter_stage("all")
                terms = self.train_step(batch_to(batch, self.device))
                self.step += 1
                images += len(batch["paths"]) * self.world
                for k, v in terms.items():
                    acc[k] = acc.get(k, 0.0) + v
                n_acc += 1
                bar.update(1)
                speed = images / max(time.perf_counter() - t0, 1e-9)
                bar.set_postfix(stage=self.stage, loss=f"{terms['loss']:.3f}", img_s=f"{speed:.2f}")
                stage_end = self.step in (self.s1, self.total)
                if self.step % sch["log_every_steps"] == 0 or stage_end:
                    row = {"kind": "train", "step": self.step, "epoch": self.epoch, "stage": self.stage,
                           "lr": self.optimizer.param_groups[0]["lr"], "images_per_s": speed,
                           **{k: v / n_acc for k, v in acc.items()}}
                    self.last_train_loss = row["loss"]
                    if self.main:
                        self.log.append(row)
                    acc, n_acc, images, t0 = {}, 0, 0, time.perf_counter()
                best = False
                if self.step % sch["val_every_steps"] == 0 or stage_end:
                    best = self.validate_and_log()
                stop = sch["stop_at_step"] is not None and self.step >= sch["stop_at_step"]
                if self.step % sch["ckpt_every_steps"] == 0 or stage_end or best or stop:
                    if self.main:
                        self.log.write()
                    self.save(best)
                if self.step >= self.total or stop:
                    break
            else:
                if self.step == steps_before and self.batch_in_epoch > batches_before:
                    raise DataError(self.train_set.root, "a whole epoch without one readable view")
                self.epoch += 1
                self.batch_in_epoch = 0
                continue
            if self.step >= self.total or stop:
                break

    def validate_and_log(self):
        if self.val_set is not None and self.main:
            row = {"kind": "val", "step": self.step, "epoch": self.epoch, "stage": self.stage,
                   **self.validate()}
        else:
            row = {"kind": "val", "step": self.step, "stage": self.stage,
                   "train_loss": getattr(self, "last_train_loss", float("nan"))}
        if self.world > 1:  # every rank steps its scheduler on rank 0's numbers
            box = [row]
            dist.broadcast_object_list(box, src=0)
            row = box[0]
        best = self.after_validation(row)
        if self.main:
            self.log.append(row)
            headline = " ".join(f"{k} {row[k]:.1f}" for k in HEADLINE if k in row)
            tqdm.write(f"step {self.step} [{self.stage}] val: loss {row.get('loss', float('nan')):.4f} {headline}")
        return best

    def summary(self):
        vals = [r for r in self.log.rows if r.get("kind") == "val"] if self.main else []
        return {"steps": self.step, "output_dir": self.out_dir, "skipped": len(self.skipped),
                "last_val": vals[-1] if vals else None, "best": self.best}


def train(cfg, resume=False):
    """Run (or resume) the training described by a resolved config; returns a summary dict."""
    trainer = Trainer(cfg, resume)
    try:
        summary = trainer.run()
    finally:
        if trainer.world > 1 and dist.is_initialized():
            dist.destroy_process_group()
    if trainer.skipped and trainer.main:
        print(f"skipped {len(trainer.skipped)} bad view(s), first: "
              f"{next(iter(trainer.skipped))}: {next(iter(trainer.skipped.values()))}", file=sys.stderr)
    return summary
