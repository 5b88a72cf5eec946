# The robot doing its task on a fixed schedule (surfaces 1-4, 8 s each), for replaying a
# scripted or recorded worker against it: set worker.model to scripted/recorded and its file.
name: scripted_cycle
system: scripted
safety: {controller: ssa}
robot_script: [[0.0, 1], [8.0, 2], [16.0, 3], [24.0, 4]]
robot_script_period: 32.0
time_limit: 60
