"""Write configs/devices/paper-desktop.yaml: the paper's desktop CPU as a device latency profile.

The StereoVoxelNet paper times every method on an Intel i7-12700K (its DrivingStereo table): the network, 17.31
GMACs, in 0.55 s, and OpenCV's StereoSGBM in 0.08 s, both on 400x880 input. Those two figures give the paper
network's ms per GMAC and SGBM's ms per megapixel (the paper states no disparity range, so SGBM is charged per
pixel here). The paper publishes nothing for the other stages; they are the project machine's calibration
(configs/devices/project-machine.yaml) scaled by the ratio of the paper network's time on the two machines, both
for its full-depth MACs at simnav's 448x256 rig (the sparse decoder at level 4 executes 1.06 GMAC, as
`benchmarks/perception.py --models sim` reports; decoded voxels left out, as the paper's figure has no such term).

    python benchmarks/paper_desktop_profile.py    # rewrites configs/devices/paper-desktop.yaml
"""

from __future__ import annotations

from simnav.resources import configs_dir
from simnav.trials.calibration import write_profile
from simnav.trials.device import DeviceProfile, StageModel, load_device_profile

#: The paper's DrivingStereo table (i7-12700K): StereoVoxelNet's MACs and runtime, SGBM's runtime, input size.
PAPER_NETWORK_GMACS = 17.31
PAPER_NETWORK_S = 0.55
PAPER_SGBM_S = 0.08
PAPER_INPUT_PX = 400 * 880
#: The paper network's executed MACs at full depth (sparse decoder, level 4) on simnav's 448x256 rig.
RIG_NETWORK_MACS = 1.0588e9


def scaled(model: StageModel, factor: float) -> StageModel:
    """`model` with every cost multiplied by `factor` (and no fit error: it was not measured)."""
    return StageModel(model.fixed_ms * factor, {u: r * factor for u, r in model.ms_per.items()})


def paper_desktop(base: DeviceProfile) -> DeviceProfile:
    """The desktop profile derived from the paper's figures and the `base` calibration (module docstring)."""
    paper_ms_per_gmac = PAPER_NETWORK_S * 1e3 / PAPER_NETWORK_GMACS
    here_ms = base.stage("stereovoxelnet/sim").ms({"macs": RIG_NETWORK_MACS})
    factor = paper_ms_per_gmac * RIG_NETWORK_MACS / 1e9 / here_ms
    stages = {name: scaled(model, factor) for name, model in base.stages.items()}
    stages["stereovoxelnet/sim"] = StageModel(0.0, {"gmacs": paper_ms_per_gmac})
    stages["sgbm"] = StageModel(0.0, {"megapixels": PAPER_SGBM_S * 1e3 / (PAPER_INPUT_PX / 1e6)})
    return DeviceProfile(
        name="paper-desktop", description="the StereoVoxelNet paper's desktop CPU (Intel i7-12700K)",
        source=f"benchmarks/paper_desktop_profile.py: the paper's DrivingStereo table (network {PAPER_NETWORK_GMACS} "
               f"GMACs in {PAPER_NETWORK_S} s, SGBM {PAPER_SGBM_S} s at 400x880); other stages {base.name} x "
               f"{factor:.3f}", stages=stages)


def main() -> None:
    """Derive the profile and write it next to the others."""
    profile = paper_desktop(load_device_profile("project-machine"))
    path = configs_dir() / "devices" / "paper-desktop.yaml"
    write_profile(profile, path, written_by="python benchmarks/paper_desktop_profile.py")
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
