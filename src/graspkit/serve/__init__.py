"""``graspkit serve``: the jobs as an HTTP service (:mod:`graspkit.serve.app`)."""
