"""``graspkit label``: a local browser app for labelling a cell's own data (docs/label.md).

- :mod:`graspkit.label.store`  the SQLite store: items, annotator sessions, an append-only event log
  (every label, skip and undo), committed when it is made;
- :mod:`graspkit.label.tasks`  the three task kinds (pick pairs, grasp rectangles, grasp points):
  what DATA holds, the pictures of an item, the model's guess, checking a label;
- :mod:`graspkit.label.export` the labels written in the formats graspkit's readers take;
- :mod:`graspkit.label.app`    the FastAPI app (items by id, never by path) and its static page.
"""
