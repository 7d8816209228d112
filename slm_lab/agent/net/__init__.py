"""The lab's nets by spec `type` name (docs/CONTRACTS.md)."""

from slm_lab.agent.net.base import Net, NetSpec
from slm_lab.agent.net.conv import ConvNet, DuelingConvNet
from slm_lab.agent.net.dueling import DuelingMLPNet
from slm_lab.agent.net.mlp import MLPNet
from slm_lab.agent.net.recurrent import RecurrentNet
from slm_lab.agent.net.torcharc import TorchArcNet

NETS: dict[str, type[Net]] = {"MLPNet": MLPNet}
NETS["DuelingMLPNet"] = DuelingMLPNet
NETS["TorchArcNet"] = TorchArcNet
NETS["ConvNet"] = ConvNet
NETS["DuelingConvNet"] = DuelingConvNet
NETS["RecurrentNet"] = RecurrentNet
# the original lab's nets that later issues bring ("not implemented yet" errors)
PLANNED_NETS = {"HydraMLPNet"}

__all__ = ["NETS", "PLANNED_NETS", "MLPNet", "Net", "NetSpec"]
