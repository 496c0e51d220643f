"""Records into tables, statistics and figures; it runs no experiment.

- :mod:`.results`: aggregation over seeds and summaries (``results.csv``'s format is
  :mod:`patrol_cli.experiment.records`)
- :mod:`.statistics`: median differences, bootstrap intervals, Mann–Whitney tests
- :mod:`.plots`: DataFrame -> Figure; :mod:`.figures`: the standard figure files
- :mod:`.drawing`: maps drawn to scale; :mod:`.animate`: GIF/MP4 of a patrol
- :mod:`.report`: ``REPORT.md`` and the paper's claims checked from the numbers
- :mod:`.timeline`: windowed idleness over time with events (``patrol plot timeline``)

The studies' reports (readings, dynamics, beyond, the leaderboards) are in
:mod:`patrol_cli.studies`.
"""
