"""The machine file: axes and their limits, presets, the plant table, time outside motion
([times]), and the import of a controller's own settings (grbl, LinuxCNC, Klipper).

config (Machine, presets, machine_from_dict), checks (key checking, MachineError),
plant_table ([plant]), times ([times] as rests in the stream), settings (machine import).
"""
