"""The ``xyc`` verbs, one module each (the ros2cli way): ``add(sub)`` adds the verb's parser
to the ``xyc`` subparsers, its ``run(args)`` parses nothing more, calls the Python API
(:mod:`..api`) and prints. What every verb shares is in :mod:`.common`."""

#: The verbs in the order ``xyc --help`` lists them.
VERBS = ("sim", "table3", "graph", "score", "compare", "plot", "bag", "topic", "node",
         "param", "sweep", "tune", "ceam", "config")
