// The Pinocchio algorithms the step loops call, declared and not defined: libpinocchio_default
// holds their instantiations for double, and a call links to those.
//
// Why not include the algorithms' headers: their definitions are inline templates, and GCC
// instantiates an inline template where it is called, even one that an `extern template`
// says is instantiated elsewhere (to be able to inline it), and even at -O0. Doing so for
// computeFrameJacobian, computeAllTerms, getFrameClassicalAcceleration and aba was over half of
// the kernel's compile time. Each declaration below is copied from Pinocchio's header (minus
// `inline` and the default arguments), and each call must use exactly the argument types of the
// library's instantiation (listed with each); the arithmetic is then the library's.

#pragma once

#include <pinocchio/multibody.hpp>

namespace pinocchio {

// aba.hpp; instantiated for q, v, tau of type Eigen::Ref<const VectorXd>.
template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl,
          typename ConfigVectorType, typename TangentVectorType1, typename TangentVectorType2>
const typename DataTpl<Scalar, Options, JointCollectionTpl>::TangentVectorType& aba(
    const ModelTpl<Scalar, Options, JointCollectionTpl>& model, DataTpl<Scalar, Options, JointCollectionTpl>& data,
    const Eigen::MatrixBase<ConfigVectorType>& q, const Eigen::MatrixBase<TangentVectorType1>& v,
    const Eigen::MatrixBase<TangentVectorType2>& tau, const Convention convention);

// frames.hpp; instantiated for q of type VectorXd and J of type Data::Matrix6x.
template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl,
          typename ConfigVectorType, typename Matrix6xLike>
void computeFrameJacobian(const ModelTpl<Scalar, Options, JointCollectionTpl>& model,
                          DataTpl<Scalar, Options, JointCollectionTpl>& data,
                          const Eigen::MatrixBase<ConfigVectorType>& q, const FrameIndex frame_id,
                          const ReferenceFrame reference_frame, const Eigen::MatrixBase<Matrix6xLike>& J);

// frames.hpp; instantiated for double.
template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl>
MotionTpl<Scalar, Options> getFrameClassicalAcceleration(const ModelTpl<Scalar, Options, JointCollectionTpl>& model,
                                                         const DataTpl<Scalar, Options, JointCollectionTpl>& data,
                                                         const FrameIndex frame_id, const ReferenceFrame rf);

namespace impl {
// compute-all-terms.hxx (what pinocchio::computeAllTerms calls); instantiated for q, v of type
// Eigen::Ref<const VectorXd>.
template <typename Scalar, int Options, template <typename, int> class JointCollectionTpl,
          typename ConfigVectorType, typename TangentVectorType>
void computeAllTerms(const ModelTpl<Scalar, Options, JointCollectionTpl>& model,
                     DataTpl<Scalar, Options, JointCollectionTpl>& data, const Eigen::MatrixBase<ConfigVectorType>& q,
                     const Eigen::MatrixBase<TangentVectorType>& v);
}  // namespace impl

}  // namespace pinocchio
