//! The batched form and the registry: auto-reset keeps final observations, a bad batch steps
//! nothing, every registered id builds from its kwargs defaults, steps and draws as declared.
use devvfs_envs::registry;
use devvfs_envs::{Action, BatchActions, EnvError, Space, VecEnv};

#[test]
fn vec_env_matches_single_envs_and_keeps_final_observations() {
    let n = 4;
    let mut venv = VecEnv::from_fn(n, || registry::make("CartPole-v1")).unwrap();
    let mut singles: Vec<_> = (0..n).map(|_| registry::make("CartPole-v1").unwrap()).collect();
    let mut obs = vec![[0f32; 4]; n];
    venv.reset(Some(10)).unwrap();
    for (i, env) in singles.iter_mut().enumerate() {
        env.reset(Some(10 + i as u64), &mut obs[i]).unwrap();
    }
    let mut ended = 0;
    for t in 0..300u32 {
        let actions: Vec<u32> = (0..n as u32).map(|i| (t / 3 + i) % 2).collect();
        venv.step(BatchActions::Discrete(&actions)).unwrap();
        for i in 0..n {
            let s = singles[i].step(Action::Discrete(actions[i]), &mut obs[i]).unwrap();
            assert_eq!((venv.rewards()[i], venv.terminated()[i], venv.truncated()[i]), (s.reward, s.terminated, s.truncated));
            let row = i * 4..(i + 1) * 4;
            if s.terminated || s.truncated {
                ended += 1;
                assert_eq!(&venv.final_obs()[row.clone()], &obs[i][..], "final observation of env {i} at step {t}");
                singles[i].reset(None, &mut obs[i]).unwrap();
            }
            assert_eq!(&venv.obs()[row], &obs[i][..], "observation of env {i} at step {t}");
        }
    }
    assert!(ended > 10, "the policy should end many episodes, ended {ended}");
}

#[test]
fn a_bad_batch_steps_nothing() {
    let mut venv = VecEnv::from_fn(3, || registry::make("LunarLanderContinuous-v3")).unwrap();
    venv.reset(Some(0)).unwrap();
    let before: Vec<_> = (0..3).map(|i| venv.env(i).state()).collect();
    let mut actions = vec![0.5f32; 6];
    actions[5] = f32::NAN;
    assert!(matches!(venv.step(BatchActions::Continuous(&actions)), Err(EnvError::ActionNotFinite { .. })));
    assert!(venv.step(BatchActions::Continuous(&actions[..4])).is_err());
    assert!(venv.step(BatchActions::Discrete(&[0, 1, 2])).is_err());
    let after: Vec<_> = (0..3).map(|i| venv.env(i).state()).collect();
    assert_eq!(before, after);
}

#[test]
fn mixed_spaces_are_refused() {
    let envs = vec![registry::make("CartPole-v1").unwrap(), registry::make("LunarLander-v3").unwrap()];
    assert!(matches!(VecEnv::new(envs), Err(EnvError::Config(_))));
    assert!(matches!(VecEnv::new(vec![]), Err(EnvError::Config(_))));
}

#[test]
fn every_registered_env_builds_from_its_kwargs_defaults_steps_and_draws() {
    for spec in registry::ENVS {
        let id = spec.id;
        let mut env = registry::make_with(id, &serde_json::Value::Object(spec.kwargs_defaults())).unwrap();
        assert_eq!(env.id(), id);
        let mut obs = vec![0f32; env.observation_space().flat_dim()];
        env.reset(Some(0), &mut obs).unwrap();
        let zeros = vec![0f32; env.action_space().flat_dim()];
        let action = match env.action_space() {
            Space::Discrete { .. } => Action::Discrete(0),
            Space::Box { .. } => Action::Continuous(&zeros),
        };
        env.step(action, &mut obs).unwrap();
        assert!(obs.iter().all(|v| v.is_finite()), "{id}");
        assert_eq!(env.render().is_some(), spec.renders, "{id}: `renders` says whether it draws");
        let Some(picture) = env.render() else { continue };
        let distinct: std::collections::HashSet<_> =
            (0..picture.height).step_by(7).flat_map(|y| (0..picture.width).step_by(7).map(move |x| (x, y))).map(|(x, y)| picture.pixel(x, y)).collect();
        assert!(distinct.len() >= 3, "{id}'s picture has only {} colours", distinct.len());
    }
    assert!(matches!(registry::make("Nope-v0"), Err(EnvError::UnknownEnv(..))));
}
