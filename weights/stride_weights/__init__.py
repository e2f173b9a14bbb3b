"""stride's PyTorch side of the cost network: architectures, the graph module
that runs a `stride.arch` layer graph, safetensors I/O and the export.

The C++ engine (inference/) reads what this package writes; both follow
DESIGN.md, "Cost network" and "Weights file".
"""
