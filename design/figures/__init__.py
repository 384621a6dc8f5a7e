"""All matplotlib plotting of the design layer, at the edge: computation modules import none of it.

Import the module you need (:mod:`.common`, :mod:`.rio`, :mod:`.aho`); importing this package
loads no matplotlib.
"""

