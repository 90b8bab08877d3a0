__version__ = "0.1.0"

import sys as _sys


def _install_gym_registration() -> None:
    """Register modelac's Gymnasium ids once gymnasium is imported, whichever comes first.

    Importing gymnasium here would load numpy before the command line sets its BLAS thread count,
    and cost every command the import; instead a one-shot finder wraps gymnasium's loader so that
    `modelac_cli.pipeline.interop.gym_registration.register_envs` runs right after gymnasium has loaded."""
    if "gymnasium" in _sys.modules:
        from modelac_cli.pipeline.interop.gym_registration import register_envs

        register_envs()
        return
    import importlib.util

    class _AfterGymnasium:
        def find_spec(self, name, path=None, target=None):
            if name != "gymnasium":
                return None
            _sys.meta_path.remove(self)
            spec = importlib.util.find_spec(name)
            if spec is None or spec.loader is None:
                return spec
            load = spec.loader.exec_module

            def exec_module(module):
                load(module)
                from modelac_cli.pipeline.interop.gym_registration import register_envs

                register_envs()

            spec.loader.exec_module = exec_module
            return spec

    if not any(type(f).__name__ == "_AfterGymnasium" for f in _sys.meta_path):
        _sys.meta_path.insert(0, _AfterGymnasium())


_install_gym_registration()
