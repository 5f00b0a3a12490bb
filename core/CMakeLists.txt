# core: four libraries, one idea each, that know nothing of GPS or of the map.
# Dependencies point one way: base <- geometry <- sources <- slam.
add_subdirectory(base)
add_subdirectory(geometry)
add_subdirectory(sources)
add_subdirectory(slam)
