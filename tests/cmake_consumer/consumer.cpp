// The CMake consumer (CMakeLists.txt beside it): a C++ host of an installed hemosph. It steps a box of
// blood, loads the installed windkessel plugin by its full path in HEMOSPH_PLUGINDIR (a host's own
// loads are never searched), then the installed haemorrhage scene, whose plugins the scene loader
// finds by name in the install's plugin directory, and steps that too. Prints one line; exit 0 on
// success.
#include <cstdio>
#include <cstring>

#include <hemosph/hemosph.h>
#include <hemosph/plugin.h>
#include <hemosph/scene.h>
#ifdef HAVE_HEMOSPH_RENDER
#include <hemosph/render.h>
#endif

static int fail(const char *what, const char *error)
{
	std::fprintf(stderr, "consumer: %s: %s\n", what, error);
	return 1;
}

int main()
{
	char error[1024];
	hsph_world_def def;
	hsph_world_def_init(&def, sizeof def);
	def.num_threads = 1;
	hsph_world *world = nullptr;
	if (hsph_world_create(&def, &world, error, sizeof error) != HSPH_OK)
		return fail("hsph_world_create", error);
	hsph_block_def block;
	hsph_block_def_init(&block, sizeof block);
	block.min[0] = 0.02f, block.min[1] = 0.04f, block.min[2] = 0.02f; // m
	block.max[0] = 0.03f, block.max[1] = 0.05f, block.max[2] = 0.03f;
	if (hsph_world_add_block(world, &block, nullptr) != HSPH_OK ||
	    hsph_world_plugin_count(world) != 0 ||
	    hsph_world_load_plugin(world, HEMOSPH_PLUGINDIR "/clotting.so", nullptr, nullptr) != HSPH_OK ||
	    hsph_world_advance(world, 1.0 / 60.0, 100000, nullptr) != HSPH_OK)
		return fail("world", hsph_world_last_error(world));
	hsph_particle_view view;
	hsph_world_get_particles(world, &view, sizeof view);
	std::size_t box = view.count;
	hsph_world_destroy(world);

	hsph_scene *scene = nullptr;
	world = nullptr;
	if (hsph_scene_load(HEMOSPH_DATADIR "/scenes/haemorrhage.ini", &scene, error, sizeof error) != HSPH_OK ||
	    hsph_scene_create_world(scene, &world, error, sizeof error) != HSPH_OK)
		return fail("scene", error);
	for (int i = 0; i < 3; ++i)
		if (hsph_world_step(world, 1e-4) != HSPH_OK)
			return fail("hsph_world_step", hsph_world_last_error(world));
	double pressure = 0.0;
	if (hsph_world_plugin_value(world, "heart", "pressure", &pressure) != HSPH_OK)
		return fail("hsph_world_plugin_value", hsph_world_last_error(world));
	unsigned plugins = hsph_world_plugin_count(world);
	hsph_world_destroy(world);
	hsph_scene_destroy(scene);

	int render = -1;
#ifdef HAVE_HEMOSPH_RENDER
	render = hsph_render_available();
#endif
	std::printf("consumer: hemosph %s: box of %zu particles stepped; haemorrhage.ini with %u plugins from the "
	            "install, heart pressure %.0f Pa; render %s\n", hsph_version_string(), box, plugins, pressure,
	            render < 0 ? "not linked" : render ? "available" : "linked, no OSMesa");
	return plugins == 2 && box > 0 ? 0 : 1;
}
