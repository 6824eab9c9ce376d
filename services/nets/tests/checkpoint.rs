//! Save-then-load of a network, its optimiser state and its normalisation statistics is exact.

use devvfs_nets::*;

#[test]
fn save_then_load_is_exact() {
    let device = inference_device();
    let mut config = ActorCriticConfig::mlp(7, &[16, 8], Activation::Tanh, ActionSpec::Gaussian { dim: 2 });
    config.goal = Some(GoalConfig { dim: 3, hidden: vec![4] });
    let ac = ActorCritic::new(&config, 11, &device).unwrap();
    let (infos, values) = param_values(&ac).unwrap();
    let names: Vec<&str> = infos.iter().map(|i| i.name.as_str()).collect();
    assert!(names.contains(&"actor.base.0.weight"), "{names:?}");
    assert!(names.contains(&"actor.goal.0.bias"));
    assert!(names.contains(&"critic.head.weight"));
    assert!(names.contains(&"log_std"));

    let mut adam = Adam::new(AdamConfig::default(), &infos.iter().map(|i| i.numel()).collect::<Vec<_>>());
    let mut p = values.clone();
    let grads: Vec<Vec<f32>> = p.iter().map(|v| v.iter().map(|x| x * 0.3 + 0.01).collect()).collect();
    let lrs = vec![1e-3; p.len()];
    adam.step(&mut p, &grads, &lrs).unwrap();
    let ac = set_param_values(ac, &p, &device).unwrap();

    let mut norm = RunningMeanStd::new(7);
    norm.update(&(0..70).map(|i| (i as f32 * 0.77).cos() * 3.0).collect::<Vec<_>>()).unwrap();

    let mut ck = Checkpoint { tensors: checkpoint::export_params("", &infos, &p), meta: serde_json::json!({"net": config}) };
    ck.add_adam("optim.", &infos, &adam);
    ck.add_normalizer("obs_norm.", &norm);
    let dir = std::env::temp_dir().join(format!("devvfs-nets-ck-{}", std::process::id()));
    ck.save(&dir).unwrap();

    let back = Checkpoint::load(&dir).unwrap();
    let config2: ActorCriticConfig = serde_json::from_value(back.meta["net"].clone()).unwrap();
    assert_eq!(config2, config);
    let fresh = ActorCritic::new(&config2, 999, &device).unwrap();
    let infos2 = param_infos(&fresh);
    let p2 = back.import_params("", &infos2).unwrap();
    assert_eq!(p2, p);
    let fresh = set_param_values(fresh, &p2, &device).unwrap();
    let mut adam2 = Adam::new(AdamConfig::default(), &infos2.iter().map(|i| i.numel()).collect::<Vec<_>>());
    back.load_adam("optim.", &infos2, &mut adam2).unwrap();
    assert_eq!(adam2.m, adam.m);
    assert_eq!(adam2.v, adam.v);
    let mut norm2 = RunningMeanStd::new(7);
    back.load_normalizer("obs_norm.", &mut norm2).unwrap();
    assert_eq!(norm2, norm);

    // Same outputs, bit for bit.
    let obs: Vec<f32> = (0..21).map(|i| (i as f32).sin()).collect();
    let a = ac.act(&obs, &mut Rng::new(3), false, true, &device).unwrap();
    let b = fresh.act(&obs, &mut Rng::new(3), false, true, &device).unwrap();
    assert_eq!(a, b);

    // PyTorch layout: a Linear weight is [out, in].
    let w = back.tensor("actor.base.0.weight").unwrap();
    assert_eq!(w.shape, vec![16, 4]);
    // A checkpoint of another shape is refused.
    let other = ActorCritic::new(&ActorCriticConfig::mlp(7, &[8], Activation::Tanh, ActionSpec::Gaussian { dim: 2 }), 0, &device).unwrap();
    assert!(back.import_params("", &param_infos(&other)).is_err());
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn gradients_flow_to_every_parameter() {
    use burn::tensor::{Tensor, TensorData};
    let device = training_device();
    let config = ActorCriticConfig::mlp(4, &[8, 8], Activation::Tanh, ActionSpec::Discrete { n: 3 });
    let ac = ActorCritic::new(&config, 1, &device).unwrap();
    let obs = Tensor::from_data(TensorData::new(vec![0.1f32; 8], [2, 4]), &device);
    let acts = ActionTensor::Discrete(Tensor::from_data(TensorData::new(vec![0i64, 2], [2, 1]), &device));
    let ev = ac.evaluate(obs, &acts).unwrap();
    let loss = ev.log_prob.sum() + ev.values.sum() + ev.entropy.sum();
    let g = param_grads(&ac, &loss.backward()).unwrap();
    assert_eq!(g.len(), param_infos(&ac).len());
    assert!(g.iter().all(|x| x.is_some()));
}
