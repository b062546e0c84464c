"""Studies run on the simulator: the reproduction of the paper's results (``reproduce``, with
its studies, figures and findings) and the speed bench of the environments (``bench``)."""
