"""Tools that ship with pyraster, built on its public API only (``import pyraster`` and the public
module names of ``pyraster/modules.py``): the command line, the Jupyter view, the benchmark
against llvmpipe, the llvmpipe reference renderer, ray-cast ground truth, the speed/accuracy
study, the gallery and the pytest image helpers.
"""
