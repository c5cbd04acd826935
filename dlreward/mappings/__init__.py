"""Named variable mappings shipped with dlreward (JSON data, see `dlreward.mapping`).

`configuration1.json` and `configuration2.json` are the two configurations of Sect. 5 of the
paper that map LongiControl's states to the arguments of the speed limit control monitor `slc`.
"""
