# The flight simulator: scenario, ground track and poses, relief, the CPU ray caster of the
# camera views (any lens), imaging effects, the GPS receiver model, truth files.
orthofuse_add_library(
  NAME orthofuse_sim
  SRCS ground_view.cc height_field.cc procedural_ground.cc sim_flight.cc sim_gps.cc sim_imaging.cc
       sim_relief.cc sim_scenario.cc sim_truth.cc sim_world.cc simulate.cc
  PUBLIC_LINK orthofuse_blender orthofuse_gps_sync
)
orthofuse_add_test(NAME app/sim/procedural_ground SRCS procedural_ground_test.cc LINK orthofuse_sim)
orthofuse_add_test(NAME app/sim/ground_view SRCS ground_view_test.cc LINK orthofuse_sim)
orthofuse_add_test(NAME app/sim/height_field SRCS height_field_test.cc LINK orthofuse_sim)
orthofuse_add_test(NAME app/sim/simulate SRCS simulate_test.cc LINK orthofuse_sim)
