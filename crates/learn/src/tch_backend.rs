//! [`ActorCritic`] on libtorch through `tch`: the only CPU framework measured to match PyTorch's
//! update speed on these networks (`ARCHITECTURE.md`). The same code runs on a CUDA device.

use std::collections::BTreeMap;
use std::path::Path;
use std::time::Instant;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};

use crate::{
    Acted, ActorCritic, AdaptiveLr, Dense, LearnError, LrSchedule, Minibatch, MlpWeights, PpoConfig, StepStats,
    UpdateTimes,
};

const ADAM_BETAS: (f64, f64) = (0.9, 0.999);
const ADAM_EPS: f64 = 1e-8;
const LOG_SQRT_2PI: f64 = 0.918_938_533_204_672_7;

/// Actor MLP, critic MLP and a learned state-independent log standard deviation, trained by Adam.
///
/// Every parameter is its own autograd leaf whose storage lies in one flat buffer: the backward pass
/// accumulates per-parameter gradients as usual, and clipping and Adam are a handful of
/// whole-buffer operations on the flat buffer instead of a handful per tensor (what
/// `torch.optim`'s fused and foreach paths achieve in Python).
pub struct TchActorCritic {
    device: Device,
    flat: Tensor,
    flat_grad: Tensor,
    params: Vec<Tensor>,
    slots: Vec<Slot>,
    /// Slot indices of (weight, bias) per layer.
    actor: Vec<(usize, usize)>,
    critic: Vec<(usize, usize)>,
    log_std: usize,
    adam_m: Tensor,
    adam_v: Tensor,
    adam_step: i64,
    dims: (usize, usize, usize),
}

/// A named parameter's place in the flat buffer.
#[derive(Debug, Clone)]
struct Slot {
    name: String,
    offset: i64,
    shape: Vec<i64>,
}

impl Slot {
    fn numel(&self) -> i64 {
        self.shape.iter().product()
    }
}

/// Appends an MLP's slots and initial values. Weights and biases are drawn as PyTorch's
/// `nn.Linear` draws them (uniform in ±1/√fan_in, what rsl_rl gets), from our own generator:
/// libtorch's is global, so two networks built at once on different threads would race for it.
fn mlp(
    name: &str,
    inputs: usize,
    hidden: &[usize],
    outputs: usize,
    rng: &mut ChaCha8Rng,
    slots: &mut Vec<Slot>,
    values: &mut Vec<f32>,
) -> Vec<(usize, usize)> {
    let mut widths = vec![inputs];
    widths.extend_from_slice(hidden);
    widths.push(outputs);
    widths
        .windows(2)
        .enumerate()
        .map(|(k, w)| {
            let bound = 1.0 / (w[0].max(1) as f32).sqrt();
            let mut add = |param: &str, shape: Vec<i64>| {
                pad_to_alignment(values);
                let slot = Slot { name: format!("{name}.{k}.{param}"), offset: values.len() as i64, shape };
                values.extend((0..slot.numel()).map(|_| rng.gen_range(-bound..=bound)));
                slots.push(slot);
                slots.len() - 1
            };
            let weight = add("weight", vec![w[1] as i64, w[0] as i64]);
            let bias = add("bias", vec![w[1] as i64]);
            (weight, bias)
        })
        .collect()
}

/// Every parameter starts on a 64-byte boundary of the flat buffer, as separately allocated
/// tensors do (GEMM kernels are measurably slower on misaligned operands).
const ALIGN_FLOATS: usize = 16;

fn pad_to_alignment(values: &mut Vec<f32>) {
    values.resize(values.len().next_multiple_of(ALIGN_FLOATS), 0.0);
}

fn to_vec(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(t.to_kind(Kind::Float).to_device(Device::Cpu).reshape([-1])).unwrap_or_default()
}

fn scalar(t: &Tensor) -> f64 {
    t.double_value(&[])
}

impl TchActorCritic {
    /// Networks initialized from `config.seed`, on the CPU.
    pub fn new(actor_dim: usize, critic_dim: usize, action_dim: usize, config: &PpoConfig) -> Self {
        Self::on_device(actor_dim, critic_dim, action_dim, config, Device::Cpu)
    }

    pub fn on_device(
        actor_dim: usize,
        critic_dim: usize,
        action_dim: usize,
        config: &PpoConfig,
        device: Device,
    ) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        let (mut slots, mut values) = (Vec::new(), Vec::new());
        let actor = mlp("actor", actor_dim, &config.actor_hidden, action_dim, &mut rng, &mut slots, &mut values);
        let critic = mlp("critic", critic_dim, &config.critic_hidden, 1, &mut rng, &mut slots, &mut values);
        pad_to_alignment(&mut values);
        slots.push(Slot { name: "log_std".into(), offset: values.len() as i64, shape: vec![action_dim as i64] });
        values.extend(std::iter::repeat_n(config.init_std.ln() as f32, action_dim));
        let log_std = slots.len() - 1;
        let flat = Tensor::from_slice(&values).to_device(device);
        let params = slots
            .iter()
            .map(|s| flat.narrow(0, s.offset, s.numel()).view(s.shape.as_slice()).detach().set_requires_grad(true))
            .collect();
        let flat_grad = flat.zeros_like();
        let adam_m = flat.zeros_like();
        let adam_v = flat.zeros_like();
        Self {
            device,
            flat,
            flat_grad,
            params,
            slots,
            actor,
            critic,
            log_std,
            adam_m,
            adam_v,
            adam_step: 0,
            dims: (actor_dim, critic_dim, action_dim),
        }
    }

    fn param(&self, slot: usize) -> Tensor {
        self.params[slot].shallow_clone()
    }

    /// The parameters' gradients, gathered into the flat gradient buffer (padding stays zero).
    fn gather_gradient(&mut self) {
        tch::no_grad(|| {
            for (slot, p) in self.slots.iter().zip(&self.params) {
                let g = p.grad();
                let mut target = self.flat_grad.narrow(0, slot.offset, slot.numel());
                if g.defined() {
                    target.copy_(&g.reshape([-1]));
                } else {
                    let _ = target.zero_();
                }
            }
        });
    }

    fn forward(&self, layers: &[(usize, usize)], x: &Tensor) -> Tensor {
        let mut h = x.shallow_clone();
        for (k, &(w, b)) in layers.iter().enumerate() {
            h = h.linear(&self.param(w), Some(self.param(b)));
            if k + 1 < layers.len() {
                h = h.elu();
            }
        }
        h
    }

    fn weights(&self, layers: &[(usize, usize)]) -> MlpWeights {
        tch::no_grad(|| MlpWeights {
            layers: layers
                .iter()
                .map(|&(w, b)| {
                    let shape = &self.slots[w].shape;
                    Dense {
                        inputs: shape[1] as usize,
                        outputs: shape[0] as usize,
                        weight: to_vec(&self.param(w)),
                        bias: to_vec(&self.param(b)),
                    }
                })
                .collect(),
        })
    }

    /// `data` as a `rows × width` tensor. On the CPU the tensor reads `data` in place (no copy of a
    /// minibatch's tens of megabytes); every caller drops it, and whatever autograd saved from it,
    /// before returning, so it never outlives the borrow.
    fn rows(&self, data: &[f32], width: usize) -> Tensor {
        let rows = data.len().checked_div(width).unwrap_or(0);
        let shape = [rows as i64, width as i64];
        if self.device == Device::Cpu {
            // SAFETY: `data` holds rows × width contiguous f32s and outlives the tensor (see above);
            // nothing writes through it.
            let borrowed = unsafe {
                Tensor::f_from_blob(data.as_ptr().cast(), &shape, &[width as i64, 1], Kind::Float, Device::Cpu)
            };
            if let Ok(t) = borrowed {
                return t;
            }
        }
        Tensor::from_slice(data).reshape(shape).to_device(self.device)
    }

    fn column(&self, data: &[f32]) -> Tensor {
        self.rows(data, 1).reshape([-1])
    }

    /// Scales the gradient to at most `max_norm`; returns its norm before.
    fn clip_gradient(&mut self, max_norm: f64) -> f64 {
        tch::no_grad(|| {
            let mut grad = self.flat_grad.shallow_clone();
            let total = scalar(&grad.norm());
            if total > max_norm {
                let _ = grad.g_mul_scalar_(max_norm / (total + 1e-6));
            }
            total
        })
    }

    /// Adam (PyTorch's defaults) on the whole flat buffer.
    fn adam(&mut self, lr: f64) {
        tch::no_grad(|| {
            let grad = &self.flat_grad;
            self.adam_step += 1;
            let (b1, b2) = ADAM_BETAS;
            let bias1 = 1.0 - b1.powi(self.adam_step as i32);
            let bias2 = 1.0 - b2.powi(self.adam_step as i32);
            let _ = self.adam_m.lerp_(grad, 1.0 - b1);
            let _ = self.adam_v.lerp_(&grad.square(), 1.0 - b2);
            let mut denom = self.adam_v.sqrt();
            let _ = denom.g_div_scalar_(bias2.sqrt());
            let _ = denom.g_add_scalar_(ADAM_EPS);
            let mut step = &self.adam_m / &denom;
            let _ = step.g_mul_scalar_(lr / bias1);
            let _ = self.flat.g_sub_(&step);
        });
    }
}

impl ActorCritic for TchActorCritic {
    fn actor_dim(&self) -> usize {
        self.dims.0
    }

    fn critic_dim(&self) -> usize {
        self.dims.1
    }

    fn action_dim(&self) -> usize {
        self.dims.2
    }

    fn act(&self, actor_obs: &[f32], noise: &[f32]) -> Acted {
        tch::no_grad(|| {
            let obs = self.rows(actor_obs, self.dims.0);
            let mean = self.forward(&self.actor, &obs);
            let noise = self.rows(noise, self.dims.2);
            let log_std = self.param(self.log_std);
            let std = log_std.exp();
            let actions = &mean + &std * &noise;
            // (a − μ)/σ is the noise itself.
            let log_prob = (noise.square() * -0.5 - &log_std - LOG_SQRT_2PI).sum_dim_intlist(1, false, Kind::Float);
            Acted { actions: to_vec(&actions), log_prob: to_vec(&log_prob), mean: to_vec(&mean), std: to_vec(&std) }
        })
    }

    fn mean_action(&self, actor_obs: &[f32]) -> Vec<f32> {
        tch::no_grad(|| to_vec(&self.forward(&self.actor, &self.rows(actor_obs, self.dims.0))))
    }

    fn values(&self, critic_obs: &[f32]) -> Vec<f32> {
        tch::no_grad(|| to_vec(&self.forward(&self.critic, &self.rows(critic_obs, self.dims.1))))
    }

    fn action_std(&self) -> Vec<f32> {
        tch::no_grad(|| to_vec(&self.param(self.log_std).exp()))
    }

    fn ppo_step(&mut self, batch: &Minibatch<'_>, config: &PpoConfig, lr: &mut AdaptiveLr) -> StepStats {
        let start = Instant::now();
        let (da, dc, na) = self.dims;
        let obs = self.rows(batch.actor_obs, da);
        let critic_obs = self.rows(batch.critic_obs, dc);
        let actions = self.rows(batch.actions, na);
        let old_mean = self.rows(batch.old_mean, na);
        let old_std = self.rows(batch.old_std, na);
        let old_log_prob = self.column(batch.old_log_prob);
        let old_values = self.column(batch.old_values);
        let advantages = self.column(batch.advantages);
        let returns = self.column(batch.returns);

        let mean = self.forward(&self.actor, &obs);
        let log_std = self.param(self.log_std).expand_as(&mean);
        let std = log_std.exp();
        let log_prob = (((&actions - &mean) / &std).square() * -0.5 - &log_std - LOG_SQRT_2PI).sum_dim_intlist(
            1,
            false,
            Kind::Float,
        );
        let entropy = (&log_std + (0.5 + LOG_SQRT_2PI)).sum_dim_intlist(1, false, Kind::Float).mean(Kind::Float);
        let kl = tch::no_grad(|| {
            let std = std.detach();
            let mean = mean.detach();
            let per_row = ((&std / &old_std).log()
                + (old_std.square() + (&old_mean - &mean).square()) / (std.square() * 2.0)
                - 0.5)
                .sum_dim_intlist(1, false, Kind::Float);
            scalar(&per_row.mean(Kind::Float))
        });
        if config.schedule == LrSchedule::Adaptive {
            lr.adapt(kl, config.min_learning_rate, config.max_learning_rate);
        }

        let ratio = (&log_prob - &old_log_prob).exp();
        let surrogate = (-&advantages * &ratio)
            .maximum(&(-&advantages * ratio.clamp(1.0 - config.clip, 1.0 + config.clip)))
            .mean(Kind::Float);
        let value = self.forward(&self.critic, &critic_obs).squeeze_dim(1);
        let value_loss = if config.clipped_value_loss {
            let clipped = &old_values + (&value - &old_values).clamp(-config.clip, config.clip);
            (&value - &returns).square().maximum(&(clipped - &returns).square()).mean(Kind::Float)
        } else {
            (&value - &returns).square().mean(Kind::Float)
        };
        let loss = &surrogate + &value_loss * config.value_coef - &entropy * config.entropy_coef;
        let forward_done = Instant::now();

        for p in &mut self.params {
            p.zero_grad();
        }
        loss.backward();
        let backward_done = Instant::now();

        self.gather_gradient();
        let grad_norm = self.clip_gradient(config.max_grad_norm);
        self.adam(lr.lr);
        let optimizer_done = Instant::now();

        StepStats {
            surrogate: scalar(&surrogate),
            value_loss: scalar(&value_loss),
            entropy: scalar(&entropy),
            kl,
            grad_norm,
            times: UpdateTimes {
                forward: forward_done - start,
                backward: backward_done - forward_done,
                optimizer: optimizer_done - backward_done,
            },
        }
    }

    fn save(&self, path: &Path) -> Result<(), LearnError> {
        let mut named: Vec<(String, Tensor)> = tch::no_grad(|| {
            (0..self.slots.len()).map(|k| (self.slots[k].name.clone(), self.param(k).detach().copy())).collect()
        });
        named.push(("adam.m".into(), self.adam_m.shallow_clone()));
        named.push(("adam.v".into(), self.adam_v.shallow_clone()));
        named.push(("adam.step".into(), Tensor::from_slice(&[self.adam_step])));
        Tensor::write_safetensors(&named, path).map_err(|e| LearnError::io(path, e))
    }

    fn load(&mut self, path: &Path) -> Result<(), LearnError> {
        let bad = |message: String| LearnError::Checkpoint { path: path.into(), message };
        let stored: BTreeMap<String, Tensor> =
            Tensor::read_safetensors(path).map_err(|e| bad(e.to_string()))?.into_iter().collect();
        let fetch = |name: &str, shape: &[i64]| -> Result<Tensor, LearnError> {
            let t = stored.get(name).ok_or_else(|| bad(format!("has no tensor `{name}`")))?;
            if t.size() != shape {
                return Err(bad(format!(
                    "`{name}` has shape {:?}, this policy's is {shape:?} (different network sizes or task?)",
                    t.size()
                )));
            }
            Ok(t.to_device(self.device))
        };
        let values = self.slots.iter().map(|slot| fetch(&slot.name, &slot.shape)).collect::<Result<Vec<_>, _>>()?;
        let total = self.flat.size();
        let (m, v) = (fetch("adam.m", &total)?, fetch("adam.v", &total)?);
        let step = stored.get("adam.step").ok_or_else(|| bad("has no tensor `adam.step`".into()))?.int64_value(&[0]);
        tch::no_grad(|| {
            for (k, value) in values.iter().enumerate() {
                self.param(k).copy_(value);
            }
            self.adam_m.copy_(&m);
            self.adam_v.copy_(&v);
        });
        self.adam_step = step;
        Ok(())
    }

    fn actor_weights(&self) -> MlpWeights {
        self.weights(&self.actor)
    }
}

impl std::fmt::Debug for TchActorCritic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("TchActorCritic").field("dims", &self.dims).field("device", &self.device).finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn small() -> PpoConfig {
        PpoConfig { actor_hidden: vec![16, 8], critic_hidden: vec![12], init_std: 0.5, ..PpoConfig::default() }
    }

    #[test]
    fn actor_matches_its_exported_weights_and_log_prob_is_the_gaussian_density() {
        let net = TchActorCritic::new(3, 5, 2, &small());
        let obs = [0.3, -1.2, 2.0, 0.0, 0.5, -0.5];
        let noise = [0.1, -2.0, 0.0, 1.0];
        let acted = net.act(&obs, &noise);
        let weights = net.actor_weights();
        for row in 0..2 {
            let mean = weights.forward(&obs[row * 3..row * 3 + 3]);
            let mut log_prob = 0.0;
            for j in 0..2 {
                assert!((f64::from(acted.mean[row * 2 + j]) - mean[j]).abs() < 1e-5);
                let z = f64::from(noise[row * 2 + j]);
                assert!((f64::from(acted.actions[row * 2 + j]) - (mean[j] + 0.5 * z)).abs() < 1e-5);
                log_prob += -0.5 * z * z - 0.5f64.ln() - LOG_SQRT_2PI;
            }
            assert!((f64::from(acted.log_prob[row]) - log_prob).abs() < 1e-5);
        }
        assert!(acted.std.iter().all(|&s| (s - 0.5).abs() < 1e-6));
        assert_eq!(net.values(&[0.0; 10]).len(), 2);
    }

    #[test]
    fn save_then_load_restores_weights_and_optimizer_state() {
        let config = small();
        let mut net = TchActorCritic::new(3, 5, 2, &config);
        let rows = 4;
        let actor_obs: Vec<f32> = (0..rows * 3).map(|i| (i as f32 * 0.37).sin()).collect();
        let critic_obs: Vec<f32> = (0..rows * 5).map(|i| (i as f32 * 0.11).cos()).collect();
        let acted = net.act(&actor_obs, &[0.3; 8]);
        let std: Vec<f32> = acted.std.iter().cycle().take(rows * 2).copied().collect();
        let batch = Minibatch {
            rows,
            actor_obs: &actor_obs,
            critic_obs: &critic_obs,
            actions: &acted.actions,
            old_log_prob: &acted.log_prob,
            old_mean: &acted.mean,
            old_std: &std,
            old_values: &[0.0; 4],
            advantages: &[1.0, -1.0, 0.5, 0.2],
            returns: &[1.0, 0.0, 2.0, 1.0],
        };
        let mut lr = AdaptiveLr { lr: 1e-3, desired_kl: None };
        net.ppo_step(&batch, &config, &mut lr);
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("policy.safetensors");
        net.save(&path).unwrap();
        let mut restored = TchActorCritic::new(3, 5, 2, &PpoConfig { seed: 99, ..config.clone() });
        assert_ne!(restored.actor_weights(), net.actor_weights());
        restored.load(&path).unwrap();
        assert_eq!(restored.actor_weights(), net.actor_weights());
        // The same next step from both: optimizer moments and step count came back too.
        let (mut lr_a, mut lr_b) = (lr, lr);
        net.ppo_step(&batch, &config, &mut lr_a);
        restored.ppo_step(&batch, &config, &mut lr_b);
        assert_eq!(restored.actor_weights(), net.actor_weights());

        let mut other = TchActorCritic::new(4, 5, 2, &config);
        let err = other.load(&path).unwrap_err().to_string();
        assert!(err.contains("shape") && err.contains("policy.safetensors"), "{err}");
    }
}
