"""The tools on top of the core and the ROS shell: the ``xyc`` command line (``cli``), scoring
from a bag alone (``scoring``, over ``bag_reader`` and ``rebuild``), inspection of bags and live
graphs (``inspection``), figures (``plots``), text reports (``report``) and the CEAM report
(``ceam_report``)."""
