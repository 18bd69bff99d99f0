"""Monitor back ends of one compiled form. ``program`` lowers core formulas, for one sampling
period, into a ``Program`` (a straight-line list of hash-consed ops); every back end runs that same
program, and the tests check that they agree with each other and with rtamt:

- ``offline``: numpy over padded ``(N, T)`` batches of whole traces, the robustness and exact verdict
  at every sample (``run``) or at t = 0 only (``run_at_zero``, what the partition needs, computing
  only the samples the windows reaching t = 0 read);
- ``online``: one sample at a time inside a step loop (``OnlineMonitor``, ``PartitionOnlineMonitor``),
  each sample's value delayed by the formula's future horizon, a three-valued verdict at t = 0 that
  decides a property as soon as the samples so far settle it, and memory bounded by the horizon;
- ``torch_backend``: torch tensors (float32/float64, any device), exact min/max with sub-gradients or
  a smooth variant with a temperature for gradient-based falsification and training losses. It is
  the only module that imports torch.
"""
