# The Qt desktop front end lives here (widgets, the simulation worker on a QThread).
# It is built only when Qt 6 is found, so the core and its tests never need Qt.
