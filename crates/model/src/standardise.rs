//! Per-column standardisation along the last axis, shared by the models that run their
//! diffusion on standardised features (the motion denoiser's `model.standardise`, G_traj's
//! `trajectory.standardise`).

use burn::tensor::{Device, Tensor, TensorData};

/// `[1, 1, width]` tensor of `values` on `device`.
pub(crate) fn row_tensor(values: &[f32], device: &Device) -> Tensor<3> {
    Tensor::from_data(
        TensorData::new(values.to_vec(), [1, 1, values.len()]),
        device,
    )
}

/// `(x - mean) / std` along the last axis.
///
/// # Shapes
/// - x, output: `[batch, frames, width]`; mean, std: `[width]`
pub(crate) fn standardised(x: Tensor<3>, mean: &[f32], std: &[f32]) -> Tensor<3> {
    let device = x.device();
    (x - row_tensor(mean, &device)) / row_tensor(std, &device)
}

/// `x * std + mean` along the last axis (the inverse of [`standardised`]).
///
/// # Shapes
/// - x, output: `[batch, frames, width]`; mean, std: `[width]`
pub(crate) fn destandardised(x: Tensor<3>, mean: &[f32], std: &[f32]) -> Tensor<3> {
    let device = x.device();
    x * row_tensor(std, &device) + row_tensor(mean, &device)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn standardising_and_back_is_the_identity() {
        let device = Device::flex();
        let x = Tensor::<3>::from_data(
            TensorData::new(vec![1.0f32, 4.0, -2.0, 8.0], [1, 2, 2]),
            &device,
        );
        let (mean, std) = ([1.0f32, 2.0], [2.0f32, 4.0]);
        let z = standardised(x.clone(), &mean, &std);
        let v: Vec<f32> = z.clone().into_data().try_to_vec::<f32>().unwrap();
        assert_eq!(v, vec![0.0, 0.5, -1.5, 1.5]);
        let back: Vec<f32> = destandardised(z, &mean, &std)
            .into_data()
            .try_to_vec::<f32>()
            .unwrap();
        assert_eq!(back, vec![1.0, 4.0, -2.0, 8.0]);
    }
}
