"""The reporting side: results tables, statistics, figures, reports and animations.

- :mod:`.results`: records -> ``results.csv``, aggregation over seeds
- :mod:`.statistics`: median differences, bootstrap intervals, Mann–Whitney tests
- :mod:`.plots`: DataFrame -> Figure; :mod:`.figures`: the standard figure files
- :mod:`.drawing`: maps drawn to scale; :mod:`.animate`: GIF/MP4 of a patrol
- :mod:`.report`: ``REPORT.md`` and the paper's claims; :mod:`.readings`: the readings
  study and ``READINGS.md``; :mod:`.beyond_report`: ``BEYOND.md``;
  :mod:`.leaderboard`: ``LEADERBOARD.md``
- :mod:`.timeline`: windowed idleness over time with events (``patrol plot timeline``);
  :mod:`.dynamic`: the dynamic-world study and ``DYNAMIC.md`` (issue #13)
"""
