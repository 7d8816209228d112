"""The lab's nets by spec `type` name (docs/CONTRACTS.md)."""

from slm_lab.agent.net.base import Net, NetSpec
from slm_lab.agent.net.dueling import DuelingMLPNet
from slm_lab.agent.net.mlp import MLPNet

NETS: dict[str, type[Net]] = {"MLPNet": MLPNet}
NETS["DuelingMLPNet"] = DuelingMLPNet
# the original lab's nets that later issues bring ("not implemented yet" errors)
PLANNED_NETS = {"ConvNet", "RecurrentNet", "DuelingConvNet", "TorchArcNet",
                "HydraMLPNet"}

__all__ = ["NETS", "PLANNED_NETS", "MLPNet", "Net", "NetSpec"]
